"""The command line shared by every study module (DESIGN.md, "Studies"):

``python -m flexrobust.studies.<name> [--json] [--out DIR] [--<override> VALUE ...]``

Each entry of the study's ``DEFAULTS`` becomes an option ``--<name-with-dashes>``. Values are
read as JSON (``0.05``, ``true``, ``[1, 2]``, ``null``); a bare word that is not JSON is kept
as a string, a comma-separated list of numbers becomes a list, and a single value given for
a sequence-valued default becomes a one-element list.
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
from typing import Callable

from ..report.files import write_figures

__all__ = ["parse_study_arguments", "run_study_command"]

log = logging.getLogger(__name__)


def _value(text: str):
    try:
        return json.loads(text)
    except json.JSONDecodeError:
        pass
    if text.lower() in ("none", "auto"):
        return None
    if "," in text:
        try:
            return [float(v) for v in text.split(",") if v.strip()]
        except ValueError:
            pass
    return text


def parse_study_arguments(argv, *, prog: str, description: str, defaults: dict):
    """Parse a study command line; returns ``(as_json, out_dir_or_None, overrides)``."""
    parser = argparse.ArgumentParser(prog=prog, description=description)
    parser.add_argument("--json", action="store_true", help="print the numbers as JSON")
    parser.add_argument("--out", metavar="DIR", default=None,
                        help="write the figures (PNG) to DIR")
    for name, default in defaults.items():
        parser.add_argument("--" + name.replace("_", "-"), dest=name, default=argparse.SUPPRESS,
                            metavar="VALUE", help=f"default {default!r} (JSON value)")
    args = vars(parser.parse_args(argv))
    as_json, out = args.pop("json"), args.pop("out")
    return as_json, out, {k: _typed(_value(v), defaults[k]) for k, v in args.items()}


def _typed(value, default):
    """A single value given for a sequence-valued default becomes a one-element list."""
    if isinstance(default, (list, tuple)) and value is not None and not isinstance(value,
                                                                                  list):
        return [value]
    return value


def run_study_command(argv, *, prog: str, description: str, defaults: dict, run: Callable,
                      summary: Callable, prefix: str, dpi: int) -> int:
    """The whole command of a study whose ``run(**overrides)`` returns a result with
    ``to_json()`` and ``figures``: ``--json`` prints the JSON object, otherwise
    ``summary(result)`` (text) is printed; figures are made only with ``--out DIR`` and are
    written there as ``<prefix><name>.png``. Returns the exit code."""
    as_json, out, overrides = parse_study_arguments(
        sys.argv[1:] if argv is None else argv, prog=prog, description=description,
        defaults=defaults)
    if out is None:
        overrides["figures"] = False
    result = run(**overrides)
    print(json.dumps(result.to_json(), indent=1) if as_json else summary(result))
    if out is not None and result.figures:
        for path in write_figures(result.figures, out, prefix=prefix, dpi=dpi):
            log.info("wrote %s", path)
    return 0
