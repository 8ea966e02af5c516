"""The ``ddbsc`` command: list and run scenes, render their output, run the validation.

Exit codes: 0 success, 1 the simulation failed (what was written is kept), 2 bad input
(scene file, arguments, folder), 130 interrupted with Ctrl-C (finished frames are kept).
"""

from __future__ import annotations

import argparse
import importlib
import importlib.util
import sys
import warnings
from pathlib import Path

from .errors import DDBSCError, SceneError, SimulationError

EXIT_OK, EXIT_FAILED, EXIT_USAGE, EXIT_INTERRUPTED = 0, 1, 2, 130


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="ddbsc", description="Dynamic disk B-spline curves: run scenes and render them."
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    sub.add_parser("scenes", help="list the built-in scenes")
    run = sub.add_parser("run", help="run a scene and write VTU/PVD frames and summary.json")
    run.add_argument("scene", metavar="SCENE_OR_FILE", help="built-in scene name or TOML file")
    run.add_argument("-o", "--output", metavar="DIR", help="output folder (results/NAME)")
    run.add_argument("--steps", type=int, metavar="N", help="number of steps (replaces duration)")
    run.add_argument("--dt", type=float, metavar="DT", help="time step")
    run.add_argument("--every", type=int, metavar="K", help="save every K-th step")
    run.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    run.add_argument(
        "--resume",
        metavar="DIR",
        help="continue the interrupted run in DIR from its last checkpoint (same SCENE, options)",
    )
    render = sub.add_parser("render", help="PNG frames, GIF, energy plot and SVGs of a run")
    render.add_argument("folder", metavar="DIR", help="output folder of `ddbsc run`")
    render.add_argument("--backend", choices=("auto", "pyvista", "matplotlib"), default="auto")
    render.add_argument("--fps", type=float, default=10.0, help="GIF frame rate")
    validate = sub.add_parser("validate", help="run the validation studies and write the report")
    validate.add_argument("-o", "--output", metavar="DIR", default="results/validation")
    validate.add_argument("--quick", action="store_true", help="reduced studies (seconds)")
    from . import bench, sweep

    sweep.add_parser(sub)
    bench.add_parser(sub)
    return parser


def _error(message: str) -> None:
    print(f"ddbsc: error: {message}", file=sys.stderr)


def cmd_scenes(args) -> int:
    from .scenes import builtin_scenes

    scenes = builtin_scenes()
    width = max(map(len, scenes))
    for name, description in scenes.items():
        print(f"{name:<{width}}  {description}")
    return EXIT_OK


def run_scene(scene, outdir, progress, on_frame, resume=False):
    """Indirection for tests: the runner the ``run`` command calls."""
    from .scenes import run_scene as runner

    return runner(scene, outdir, progress=progress, on_frame=on_frame, resume=resume)


def run_overrides(args) -> dict:
    """Scene overrides of the ``--steps``, ``--dt`` and ``--every`` options that were given."""
    pairs = (
        ("simulation.steps", args.steps),
        ("simulation.dt", args.dt),
        ("output.every", args.every),
    )
    return {key: value for key, value in pairs if value is not None}


def cmd_run(args) -> int:
    from .scenes import load_scene

    scene = load_scene(args.scene, run_overrides(args))
    if args.resume is not None:
        if args.output is not None and Path(args.output).resolve() != Path(args.resume).resolve():
            _error(f"--resume {args.resume} and -o {args.output}: give one output folder")
            return EXIT_USAGE
        if not Path(args.resume).is_dir():
            _error(f"--resume {args.resume}: no such folder")
            return EXIT_USAGE
        args.output = args.resume
    outdir = Path(args.output or Path("results") / scene.name)
    try:
        outdir.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        _error(f"cannot create the output folder {outdir}: {err.strerror or err}")
        return EXIT_USAGE
    frames = []
    try:
        resume = {"resume": True} if args.resume is not None else {}
        summaries = run_scene(scene, outdir, not args.quiet, frames.append, **resume)
    except KeyboardInterrupt:
        newline = "\n" if sys.stderr.isatty() else ""  # end the progress bar's line
        print(
            f"{newline}interrupted: {len(frames)} finished frames and valid .pvd collections "
            f"kept in {outdir}",
            file=sys.stderr,
        )
        return EXIT_INTERRUPTED
    except SimulationError as err:
        _error(f"{err} ({len(frames)} frames written so far kept in {outdir})")
        return EXIT_FAILED
    except OSError as err:
        _error(f"cannot write to {outdir}: {err.strerror or err}")
        return EXIT_USAGE
    wall = sum(s["timings"]["wall_s"] for s in summaries)
    more = " more" if args.resume is not None else ""
    print(f"wrote {len(frames)}{more} frames of {scene.name} to {outdir} in {wall:.2f} s")
    return EXIT_OK


def cmd_render(args) -> int:
    from .render import render

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", RuntimeWarning)
        written = render(args.folder, backend=args.backend, fps=args.fps)
    for warning in caught:
        print(f"ddbsc: warning: {warning.message}", file=sys.stderr)
    out = Path(args.folder) / "render"
    print(
        f"wrote {len(written['png'])} PNG frames, {out / 'animation.gif'}, "
        f"{len(written['svg'])} SVG outlines"
        + (f" and {written['energy'][0]}" if written["energy"] else "")
    )
    return EXIT_OK


def cmd_validate(args) -> int:
    try:
        spec = importlib.util.find_spec("validation.report")
    except ModuleNotFoundError:
        spec = None
    if spec is None:
        _error("the validation suite (validation.report) is not installed in this checkout")
        return EXIT_USAGE
    report = importlib.import_module("validation.report")
    result = report.main(args.output, quick=True) if args.quick else report.main(args.output)
    if isinstance(result, int):
        return result
    if result is not None:
        print(f"wrote {result}")
    return EXIT_OK


def cmd_sweep(args) -> int:
    from .sweep import command

    return command(args)


def cmd_bench(args) -> int:
    from .bench import command

    return command(args)


COMMANDS = {
    "scenes": cmd_scenes,
    "run": cmd_run,
    "render": cmd_render,
    "validate": cmd_validate,
    "sweep": cmd_sweep,
    "bench": cmd_bench,
}


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``ddbsc``; returns the exit code.

    Parameters
    ----------
    argv : list of str, optional
        Arguments without the program name; default ``sys.argv[1:]``.
    """
    try:
        args = _parser().parse_args(argv)
    except SystemExit as exc:  # argparse: --help (0) or a usage error (2)
        return int(exc.code or 0)
    try:
        return COMMANDS[args.command](args)
    except (SceneError, DDBSCError) as err:
        _error(str(err))
        return EXIT_USAGE
    except KeyboardInterrupt:
        print("\ninterrupted", file=sys.stderr)
        return EXIT_INTERRUPTED


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
