"""``ddbsc validate``: run the validation studies and write their report.

The studies are the repository's ``validation/`` folder, found and imported by
:mod:`ddbsc.cli.checkout`.
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

from .checkout import find_suite, load_suite_module, suite_roots
from .common import EXIT_FAILED, EXIT_OK, EXIT_USAGE, error, warning

HELP = "run the validation studies and write the report"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The report's folder and ``--quick``."""
    parser.add_argument("-o", "--output", metavar="DIR", default="results/validation")
    parser.add_argument("--quick", action="store_true", help="reduced studies (seconds)")


def _unwritable(folder: Path) -> str | None:
    """Why files cannot be written in ``folder`` (created if missing), or None."""
    try:
        folder.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=folder):
            pass
    except OSError as err:
        return err.strerror or str(err)
    except ValueError as err:  # a NUL in the name
        return str(err)
    return None


def run(args: argparse.Namespace) -> int:
    """Write the report; 1 if a claim of it fails, 2 if the validation suite is not found."""
    roots = suite_roots()
    root = find_suite(roots)
    if root is None:
        where = " or ".join(str(r) for r in dict.fromkeys(roots))
        error(
            f"the validation suite (validation/report.py) is not in {where}: `ddbsc validate` "
            "runs in a source checkout of ddbsc, where validation/ sits beside ddbsc/"
        )
        return EXIT_USAGE
    problem = _unwritable(Path(args.output))
    if problem:  # before the studies' minute of work, not after it
        error(f"cannot create the output folder {args.output}: {problem}")
        return EXIT_USAGE
    try:
        report = load_suite_module(root, "report")
    except ImportError as err:
        error(f"cannot import the validation suite of {root}: {err}")
        return EXIT_USAGE
    if hasattr(report, "validate"):
        outcome = report.validate(args.output, quick=args.quick)
        print(f"wrote {outcome.path}")
        for number in getattr(outcome, "slow", ()):
            warning(
                f"timing claim {number} of the report fails: a wall-clock ratio on this "
                "machine, which its other load moves (not counted as a failure)"
            )
        if outcome.failed:
            error(
                f"{len(outcome.failed)} claims of the report fail ({', '.join(outcome.failed)}): "
                f"see their rows in {outcome.path}"
            )
            return EXIT_FAILED
        return EXIT_OK
    result = report.main(args.output, quick=True) if args.quick else report.main(args.output)
    if isinstance(result, int):
        return result
    if result is not None:
        print(f"wrote {result}")
    return EXIT_OK
