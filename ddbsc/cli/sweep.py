"""``ddbsc sweep SCENE --set KEY=V1,V2 ...``: every combination of the values as Dask tasks.

The sweep itself (variants, tasks, the comparison files) is :mod:`ddbsc.sweep`.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

from ..errors import SceneError
from .common import EXIT_FAILED, EXIT_OK, add_override_arguments, run_overrides

#: Most local worker processes (each a Python with the engine: about 300 MB).
MAX_WORKERS = 64

HELP = "run every combination of --set values as tasks on Dask"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The scene, the ``--set`` options, the Dask cluster and the per-variant overrides."""
    parser.add_argument("scene", metavar="SCENE_OR_FILE", help="built-in scene name or TOML file")
    parser.add_argument(
        "--set",
        dest="sets",
        action="append",
        default=[],
        metavar="KEY=V1,V2",
        help="a key path and its values (repeatable; every combination is run)",
    )
    parser.add_argument("--scheduler", metavar="ADDRESS", help="Dask scheduler (default: local)")
    parser.add_argument("--workers", type=int, default=2, metavar="N", help="local workers (2)")
    parser.add_argument("-o", "--output", metavar="DIR", help="output folder (results/NAME-sweep)")
    parser.add_argument("--steps", type=int, metavar="N", help="number of steps of every variant")
    parser.add_argument("--dt", type=float, metavar="DT", help="time step of every variant")
    parser.add_argument("--every", type=int, metavar="K", help="save every K-th step")
    add_override_arguments(parser)


def run(args: argparse.Namespace) -> int:
    """Run the sweep; 0 if every variant completed, 1 if one failed (bad input raises).

    Raises
    ------
    SceneError
        For bad ``--set`` or ``--workers`` values and a broken scene (exit code 2).
    """
    # Dask's own warnings (a cancelled task after Ctrl-C, a worker killed at shutdown) are
    # not the command's messages; its workers read this too.
    os.environ.setdefault("DASK_LOGGING__DISTRIBUTED", "error")
    from ..output.folder import safe_component
    from ..scenes import load_scene
    from ..sweep import check_sweep, parse_sets, sweep

    sets = parse_sets(args.sets)
    if not sets:
        raise SceneError("sweep: give at least one --set KEY=V1,V2,...")
    if not 1 <= args.workers <= MAX_WORKERS:
        raise SceneError(f"sweep: --workers must be 1 to {MAX_WORKERS}")
    base = run_overrides(args)
    scene = load_scene(args.scene, base)
    outdir = Path(args.output or Path("results") / f"{safe_component(scene.name)}-sweep")
    n = check_sweep(args.scene, sets, base)
    where = args.scheduler or f"a local cluster of {args.workers} workers"
    print(f"sweep of {scene.name}: {n} variants on {where}", file=sys.stderr)

    def report(r):
        if r["status"] == "completed":
            print(f"  done    {r['label']}  ({r['wall_s']:.1f} s)", file=sys.stderr)
        else:
            print(f"  FAILED  {r['label']} {r['values']}: {r['error']}", file=sys.stderr)

    start = time.perf_counter()
    records = sweep(
        args.scene,
        sets,
        outdir,
        scheduler=args.scheduler,
        n_workers=args.workers,
        base=base,
        report=report,
        check=False,
    )
    failed = [r for r in records if r["status"] != "completed"]
    print(
        f"wrote {outdir / 'sweep.csv'}, sweep.md and sweep.png: {len(records) - len(failed)} of "
        f"{len(records)} variants completed in {time.perf_counter() - start:.1f} s"
    )
    for r in failed:
        print(f"ddbsc: failed variant {r['label']} {r['values']}: {r['error']}", file=sys.stderr)
    return EXIT_FAILED if failed else EXIT_OK
