"""flexrobust: robust control of flexible robots.

From a model or from measurements to a robust controller with a certificate: model
(``models``), simulate (``sim``), identify (``ident``), bound the uncertainty (``design``),
synthesise and verify (``robust``), report (``report``). See ``docs/architecture.md``.

This file only re-exports. Names resolve lazily (PEP 562) so that ``import flexrobust`` stays
fast and heavy optional layers (Pinocchio, cvxpy, matplotlib) load only when used; the table
below is the whole public API in one place.
"""

from __future__ import annotations

import importlib

from .errors import (AssumptionError, ConvergenceError, DataError, DimensionError,
                     FlexRobustError, FlexRobustWarning, InputError, LowCoherenceWarning,
                     ModelError, NotReadyError, NumericalWarning, SimulationError,
                     SynthesisError)

__version__ = "0.1.0"

# public name -> module that defines it
_EXPORTS = {
    # lti: conventions over python-control
    "freqresp": "flexrobust.lti.freqresp",
    "frd_from_array": "flexrobust.lti.freqresp",
    "frd_to_array": "flexrobust.lti.freqresp",
    "frequency_grid": "flexrobust.lti.grids",
    # uncertain systems
    "ureal": "flexrobust.uncertain.elements",
    "ucomplex": "flexrobust.uncertain.elements",
    "ultidyn": "flexrobust.uncertain.elements",
    "UncertainSystem": "flexrobust.uncertain.system",
    "feedback": "flexrobust.uncertain.system",
    "lft": "flexrobust.uncertain.system",
    "Block": "flexrobust.uncertain.blocks",
    "BlockStructure": "flexrobust.uncertain.blocks",
    # robust analysis (mu bounds: branch mu; robstab/wcgain: lead)
    "mussv": "flexrobust.robust.mussv",
    "MuResult": "flexrobust.robust.mussv",
    "MuScalings": "flexrobust.robust.mussv",
    "robstab": "flexrobust.robust.robstab",
    "wcgain": "flexrobust.robust.wcgain",
    # simulation (branch sim)
    "Plant": "flexrobust.sim.plant",
    "LinearPlant": "flexrobust.sim.linear",
    "simulate": "flexrobust.sim.simulate",
    "SimulationResult": "flexrobust.sim.result",
    # robust synthesis (branch hinf)
    "hinfsyn": "flexrobust.robust.hinfsyn",
    "HinfsynResult": "flexrobust.robust.hinfsyn",
    "NoStabilisingControllerError": "flexrobust.robust.hinfsyn",
    "hinfnorm": "flexrobust.robust.hinfnorm",
    "stability_margin": "flexrobust.robust.hinfnorm",
    "lower_lft": "flexrobust.robust.interconnections",
    "mixsyn_plant": "flexrobust.robust.interconnections",
    "robust_performance_plant": "flexrobust.robust.interconnections",
    "performance_plant": "flexrobust.robust.interconnections",
    "uncertainty_lft": "flexrobust.robust.interconnections",
    "named_plant": "flexrobust.robust.interconnections",
    "GeneralizedPlant": "flexrobust.robust.interconnections",
    "balred": "flexrobust.robust.reduction",
    "ncfmr": "flexrobust.robust.reduction",
    "c2d": "flexrobust.lti.discretize",
    "d2c": "flexrobust.lti.discretize",
    # robust synthesis: mu-synthesis (branch musyn)
    "musyn": "flexrobust.robust.musyn",
    "MusynResult": "flexrobust.robust.musyn",
    "MusynIteration": "flexrobust.robust.musyn",
    "ReducedController": "flexrobust.robust.controller_reduction",
    # identification and uncertainty characterisation (branch ident)
    "fit_magnitude": "flexrobust.lti.magfit",
    "fit_magnitude_auto": "flexrobust.lti.magfit",
    "describing_function": "flexrobust.design.describing_functions",
    "ucover": "flexrobust.design.ucover",
    "stiffness_sector": "flexrobust.design.conic_sector",
    "friction_weight": "flexrobust.design.describing_function_weights",
    "hysteresis_weight": "flexrobust.design.describing_function_weights",
    "frf_estimate": "flexrobust.ident.frf_estimate",
    "closed_loop_frf": "flexrobust.ident.closed_loop_frf",
    "nominal_frf": "flexrobust.ident.nominal_frf",
    "parametric_fit": "flexrobust.ident.parametric_fit",
    "coupling_check": "flexrobust.ident.coupling_check",
    "sector": "flexrobust.robust.sector",
    "in_sector": "flexrobust.robust.sector",
    "circle_criterion": "flexrobust.robust.sector",
    # flexible link with unknown payload: GPI control, algebraic estimation (branch gpi)
    "gpi_design": "flexrobust.design.gpi",
    "gpi_design_for": "flexrobust.design.gpi",
    "TwoStageGPIController": "flexrobust.design.gpi",
    "AdaptiveGPIController": "flexrobust.design.adaptive_switching",
    "AlgebraicFrequencyEstimator": "flexrobust.ident.algebraic_estimator",
    "ReliabilityRule": "flexrobust.ident.algebraic_estimator",
    "estimate_natural_frequency": "flexrobust.ident.algebraic_estimator",
    # passivity of flexible multibody systems (branch passivity; controllers in fr.passivity)
    "positive_real": "flexrobust.robust.positive_real",
}

# public subpackages / modules reachable as attributes (fr.models, fr.nonlinearities, ...)
_MODULES = {
    "lti": "flexrobust.lti",
    "uncertain": "flexrobust.uncertain",
    "robust": "flexrobust.robust",
    "models": "flexrobust.models",
    "sim": "flexrobust.sim",
    "ident": "flexrobust.ident",
    "design": "flexrobust.design",
    "studies": "flexrobust.studies",
    "report": "flexrobust.report",
    "nonlinearities": "flexrobust.design.nonlinearities",
    "passivity": "flexrobust.design.passivity",
}

__all__ = sorted([*_EXPORTS, *_MODULES, "FlexRobustError", "InputError", "DimensionError",
                  "DataError", "ModelError", "AssumptionError", "SynthesisError",
                  "ConvergenceError", "SimulationError", "NotReadyError", "FlexRobustWarning",
                  "LowCoherenceWarning", "NumericalWarning"])


def __getattr__(name: str):
    if name in _EXPORTS:
        value = getattr(importlib.import_module(_EXPORTS[name]), name)
    elif name in _MODULES:
        value = importlib.import_module(_MODULES[name])
    else:
        raise AttributeError(f"module 'flexrobust' has no attribute {name!r}")
    globals()[name] = value
    return value


def __dir__():
    return __all__
