"""The ``flexrobust`` command: a thin front end over the studies and the demo.

``flexrobust list``                      the available studies, one line each
``flexrobust study NAME [ARGS ...]``     run ``flexrobust.studies.NAME`` (same arguments as
                                         ``python -m flexrobust.studies.NAME``)
``flexrobust demo [--out DIR]``          the bundled example of ``make demo``
"""

from __future__ import annotations

import argparse
import importlib
import pkgutil
import sys

from . import studies

__all__ = ["main", "study_names"]


def study_names() -> list[str]:
    """Names of the study modules (``flexrobust.studies.<name>``)."""
    return sorted(m.name for m in pkgutil.iter_modules(studies.__path__)
                  if not m.name.startswith("_"))


def _summary(name: str) -> str:
    doc = importlib.import_module(f"flexrobust.studies.{name}").__doc__ or ""
    return doc.strip().splitlines()[0] if doc.strip() else ""


def main(argv=None) -> int:
    """Entry point of the ``flexrobust`` command; returns the exit code."""
    argv = sys.argv[1:] if argv is None else list(argv)
    parser = argparse.ArgumentParser(prog="flexrobust", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    sub.add_parser("list", help="list the studies")
    run = sub.add_parser("study", help="run a study", add_help=False)
    run.add_argument("name", choices=study_names())
    sub.add_parser("demo", help="run the bundled example", add_help=False)
    args, rest = parser.parse_known_args(argv)
    if args.command == "list":
        for name in study_names():
            print(f"{name:24s} {_summary(name)}")
        return 0
    if args.command == "demo":
        return importlib.import_module("flexrobust.demo").main(rest)
    return importlib.import_module(f"flexrobust.studies.{args.name}").main(rest)


if __name__ == "__main__":
    sys.exit(main())
