"""Robust analysis and synthesis: structured singular value bounds (mussv), robust stability
(robstab) and worst-case gain (wcgain), H-infinity synthesis and norms, interconnection
builders, controller reduction, mu-synthesis (musyn), sector and circle-criterion certificates."""

from .hinfnorm import HinfNorm, hinfnorm, hinfnorm_below, stability_margin
from .hinfsyn import HinfsynInfo, HinfsynResult, NoStabilisingControllerError, hinfsyn
from .interconnections import (GeneralizedPlant, UncertainLFT, lower_lft, mixsyn_plant,
                               named_plant, performance_plant, robust_performance_plant,
                               uncertainty_lft)
from .controller_reduction import ReducedController, reduce_controller
from .mussv import MuResult, MuScalings, mussv
from .musyn import MusynIteration, MusynResult, musyn
from .reduction import ReductionResult, balred, ncfmr
from .robstab import RobustStabilityResult, robstab
from .sector import CircleCriterion, Sector, circle_criterion, in_sector, sector
from .wcgain import WorstCaseGainResult, wcgain

__all__ = ["HinfNorm", "hinfnorm", "hinfnorm_below", "stability_margin",
           "HinfsynInfo", "HinfsynResult", "NoStabilisingControllerError", "hinfsyn",
           "GeneralizedPlant", "UncertainLFT", "lower_lft", "mixsyn_plant", "named_plant",
           "performance_plant", "robust_performance_plant", "uncertainty_lft",
           "MuResult", "MuScalings", "mussv", "MusynIteration", "MusynResult", "musyn",
           "ReducedController", "reduce_controller", "ReductionResult", "balred", "ncfmr",
           "RobustStabilityResult", "robstab", "WorstCaseGainResult", "wcgain",
           "CircleCriterion", "Sector", "circle_criterion", "in_sector", "sector"]
