"""``ddbsc compare SCENE``: the paper's finite differences against quadrature, on the scene's
own curves.

The comparison is :mod:`validation.compare` of the repository (the functions of the
validation report, against :mod:`fem_reference`): like ``ddbsc validate`` it runs in a source
checkout, where ``validation/`` and ``fem_reference/`` sit beside ``ddbsc/``.
"""

from __future__ import annotations

import argparse
import logging
import time
from pathlib import Path

from ..errors import DDBSCError
from .checkout import find_suite, load_suite_module, suite_roots
from .common import EXIT_OK, EXIT_USAGE, error

HELP = "compare the paper's finite differences with quadrature on a scene's curves"

#: Most frames of ``--frames`` (each costs one reference assembly per curve).
MAX_FRAMES = 50

log = logging.getLogger(__name__)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The scene, the output folder, the curves, ``--frames`` and ``--quick``."""
    parser.add_argument("scene", metavar="SCENE_OR_FILE", help="built-in scene name or TOML file")
    parser.add_argument(
        "-o", "--output", metavar="DIR", help="report folder (results/NAME-compare)"
    )
    parser.add_argument(
        "--curve",
        dest="curves",
        action="append",
        default=[],
        metavar="NAME",
        help="only this curve (repeatable; default: every curve of the scene)",
    )
    parser.add_argument(
        "--frames",
        type=int,
        default=0,
        metavar="N",
        help="also compare at N frames of the simulation, evenly spaced (K changes with the shape)",
    )
    parser.add_argument("--steps", type=int, metavar="N", help="steps of the run for --frames")
    parser.add_argument(
        "--set",
        dest="sets",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="set a key path of the scene (repeatable)",
    )
    parser.add_argument(
        "--quick", action="store_true", help="no refinement ladders and no timing (seconds)"
    )


def _frame_steps(steps: int, frames: int) -> list[int]:
    if frames == 1:
        return [0]
    return sorted({round(k * steps / (frames - 1)) for k in range(frames)})


def run(args: argparse.Namespace) -> int:
    """Write the comparison report; 2 for bad input or without the validation suite."""
    from ..scenes import load_scene
    from ..scenes.build import build_grid
    from ..sweep import parse_sets

    if not 0 <= args.frames <= MAX_FRAMES:
        raise DDBSCError(f"compare: --frames must be 0 to {MAX_FRAMES}, got {args.frames}")
    overrides = {key: values[0] for key, values in parse_sets(args.sets, single=True).items()}
    if args.steps is not None:
        overrides["simulation.steps"] = args.steps
    scene = load_scene(args.scene, overrides)
    roots = suite_roots()
    root = find_suite(roots)
    if root is None:
        where = " or ".join(str(r) for r in dict.fromkeys(roots))
        error(
            f"compare needs the validation suite and fem_reference of a source checkout "
            f"(validation/ beside ddbsc/), not found in {where}"
        )
        return EXIT_USAGE
    try:
        study = load_suite_module(root, "compare")
    except ImportError as err:
        error(f"cannot import the comparison of the validation suite of {root}: {err}")
        return EXIT_USAGE
    run_ = scene.runs[0]
    bodies = run_.bodies
    if args.curves:
        known = [b.name for b in bodies]
        missing = [c for c in args.curves if c not in known]
        if missing:
            raise DDBSCError(
                f"compare: no curve {missing[0]!r} in {scene.name} (curves: {', '.join(known)})"
            )
        bodies = [b for b in bodies if b.name in args.curves]
    outdir = Path(args.output or Path("results") / f"{scene.name}-compare")
    start = time.perf_counter()
    comparisons = []
    for body in bodies:
        log.info("comparing %s (%d disks)", body.name, body.curve.n_disks)
        extra = None if run_.grid.text == "gauss" else build_grid(run_.grid, body.curve)
        comparisons.append(
            study.compare_curve(
                body.curve,
                body.material,
                body.name,
                extra_grid=extra,
                ladders=not args.quick,
                timing=not args.quick,
            )
        )
    notes = []
    if scene.is_sweep:
        notes.append(f"The scene is a sweep; compared: its first run ({run_.label}).\n")
    if args.frames:
        at = set(_frame_steps(run_.steps, args.frames))
        index = {id(b): i for i, b in enumerate(run_.bodies)}
        sims = run_.simulations()
        chosen = [(c, sims[index[id(b)]], b) for c, b in zip(comparisons, bodies, strict=True)]
        for step in range(run_.steps + 1):
            if step > 0:
                for _, sim, _ in chosen:
                    sim.step()
            if step in at:
                log.info("frame at step %d", step)
                for comparison, sim, body in chosen:
                    comparison.frames.append(
                        {
                            "step": step,
                            "time": float(sim.state.time),
                            "errors": study.frame_errors(sim.state.curve, body.material),
                        }
                    )
    try:
        path = study.write_report(comparisons, outdir, scene.name, notes)
    except OSError as err:
        error(f"cannot write the report to {outdir}: {err.strerror or err}")
        return EXIT_USAGE
    for c in comparisons:
        k = {g.name: g.errors["K"] for g in c.grids}
        print(
            f"{c.name}: K error uniform {k['uniform']:.3g}, knot-aligned {k['knot-aligned']:.3g}, "
            f"Gauss {k['gauss']:.3g}"
        )
    print(f"wrote {path} in {time.perf_counter() - start:.1f} s")
    return EXIT_OK
