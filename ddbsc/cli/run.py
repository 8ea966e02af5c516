"""``ddbsc run SCENE``: run a scene and write its VTU/PVD frames and ``summary.json``."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ..errors import SimulationError, Terminated
from .common import (
    EXIT_FAILED,
    EXIT_INTERRUPTED,
    EXIT_OK,
    EXIT_TERMINATED,
    EXIT_USAGE,
    add_override_arguments,
    error,
    run_overrides,
    show_progress,
)

HELP = "run a scene and write VTU/PVD frames and summary.json"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The scene, the output folder, the overrides and ``--resume``."""
    parser.add_argument("scene", metavar="SCENE_OR_FILE", help="built-in scene name or TOML file")
    parser.add_argument("-o", "--output", metavar="DIR", help="output folder (results/NAME)")
    parser.add_argument(
        "--steps", type=int, metavar="N", help="number of steps (replaces duration)"
    )
    parser.add_argument("--dt", type=float, metavar="DT", help="time step")
    parser.add_argument("--every", type=int, metavar="K", help="save every K-th step")
    add_override_arguments(parser)
    parser.add_argument(
        "--set",
        dest="sets",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="set a key path of the scene, e.g. material.alpha=80 (repeatable)",
    )
    parser.add_argument(
        "--resume",
        metavar="DIR",
        help="continue the interrupted run in DIR from its last checkpoint (same SCENE, options)",
    )
    parser.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="run the curves in chunks as Dask tasks: a scheduler's address, or local[:N] "
        "for a local cluster of N workers (2)",
    )
    parser.add_argument(
        "--chunk",
        type=int,
        metavar="S",
        help="curves per chunk (default 2048); without --scheduler the chunks run one after "
        "another in this process",
    )


def run_scene(
    scene,
    outdir: Path,
    progress: bool | None,
    on_frame,
    resume: bool = False,
    writer: str = "auto",
) -> list[dict]:
    """The runner this command calls (:func:`ddbsc.scenes.run_scene`); tests replace it."""
    from ..scenes import run_scene as runner

    return runner(scene, outdir, progress=progress, on_frame=on_frame, resume=resume, writer=writer)


def overrides(args: argparse.Namespace) -> dict:
    """The scene overrides of ``--set`` and of the options (``--steps``, ``--grid``, ...).

    Raises
    ------
    SceneError
        For a malformed ``--set``, or a key given both by ``--set`` and by an option.
    """
    from ..errors import SceneError
    from ..sweep import parse_sets

    sets = {key: values[0] for key, values in parse_sets(args.sets, single=True).items()}
    options = run_overrides(args)
    both = sorted(sets.keys() & options.keys())
    if both:
        raise SceneError(f"--set {both[0]}: also given by its own option; give it once")
    return sets | options


def run(args: argparse.Namespace) -> int:
    """Run the scene; 0 when it completed, 1 when the simulation failed, 130 on Ctrl-C, 143
    on SIGTERM."""
    from ..output.folder import safe_component
    from ..scenes import load_scene

    chunked = args.scheduler is not None or args.chunk is not None
    chunk = None
    if chunked:  # the memory limit applies to one chunk
        from ..distributed import DEFAULT_CHUNK

        chunk = DEFAULT_CHUNK if args.chunk is None else args.chunk
        if not 1 <= chunk <= 10**7:
            error(f"--chunk must be a whole number from 1 to 10000000, got {chunk}")
            return EXIT_USAGE
    scene = load_scene(args.scene, overrides(args), chunk=chunk)
    if args.resume is not None:
        if args.output is not None and Path(args.output).resolve() != Path(args.resume).resolve():
            error(f"--resume {args.resume} and -o {args.output}: give one output folder")
            return EXIT_USAGE
        if not Path(args.resume).is_dir():
            error(f"--resume {args.resume}: no such folder")
            return EXIT_USAGE
        args.output = args.resume
    outdir = Path(args.output or Path("results") / safe_component(scene.name))
    try:
        outdir.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        error(f"cannot create the output folder {outdir}: {err.strerror or err}")
        return EXIT_USAGE
    if args.resume is not None and not chunked and (Path(args.resume) / "chunks.json").is_file():
        error(
            f"--resume {args.resume}: a run in chunks; resume it with its --chunk (and a "
            "--scheduler, or none to run the chunks here)"
        )
        return EXIT_USAGE
    if chunked:
        return _run_chunked(args, scene, outdir, chunk)
    frames = []
    try:
        resume = {"resume": True} if args.resume is not None else {}
        summaries = run_scene(scene, outdir, show_progress(args), frames.append, **resume)
    except KeyboardInterrupt as err:
        newline = "\n" if sys.stderr.isatty() else ""  # end the progress bar's line
        how = "terminated" if isinstance(err, Terminated) else "interrupted"
        print(
            f"{newline}{how}: {len(frames)} finished frames and valid .pvd collections "
            f"kept in {outdir}",
            file=sys.stderr,
        )
        return EXIT_TERMINATED if isinstance(err, Terminated) else EXIT_INTERRUPTED
    except SimulationError as err:
        error(f"{err} ({len(frames)} frames written so far kept in {outdir})")
        return EXIT_FAILED
    except OSError as err:
        error(f"cannot write to {outdir}: {err.strerror or err}")
        return EXIT_USAGE
    wall = sum(s["timings"]["wall_s"] for s in summaries)
    more = " more" if args.resume is not None else ""
    print(f"wrote {len(frames)}{more} frames of {scene.name} to {outdir} in {wall:.2f} s")
    return EXIT_OK


def _run_chunked(args: argparse.Namespace, scene, outdir: Path, chunk: int) -> int:
    """``--scheduler`` / ``--chunk``: the scene in chunks of curves (:mod:`ddbsc.distributed`);
    0 when every chunk completed, 1 when one failed (the others are kept)."""
    import os

    from ..distributed import parse_scheduler, partition, run_chunks

    os.environ.setdefault("DASK_LOGGING__DISTRIBUTED", "error")
    address, workers = parse_scheduler(args.scheduler)
    n = len(partition(scene.runs[0], chunk)) if not scene.is_sweep else 0
    where = address or (f"a local cluster of {workers} workers" if workers else "this process")
    print(f"{scene.name}: {n} chunks of at most {chunk} curves on {where}", file=sys.stderr)

    def report(r):
        if r["status"] != "completed":
            names = ", ".join(r["curves"][:4]) + (" ..." if len(r["curves"]) > 4 else "")
            print(f"  FAILED  chunk {r['index']} ({names}): {r['error']}", file=sys.stderr)

    try:
        summary = run_chunks(
            scene,
            outdir,
            source=args.scene,
            overrides=overrides(args),
            chunk=chunk,
            scheduler=address,
            n_workers=workers,
            resume=args.resume is not None,
            report=report,
        )
    except KeyboardInterrupt:
        print(f"interrupted: the chunks' frames and checkpoints kept in {outdir}", file=sys.stderr)
        return EXIT_INTERRUPTED
    except OSError as err:
        error(f"cannot write to {outdir}: {err.strerror or err}")
        return EXIT_USAGE
    if summary["status"] != "completed":
        error(f"{summary['message']} (the other chunks' output kept in {outdir})")
        return EXIT_FAILED
    print(
        f"wrote {summary['frames']['count']} frames of {scene.name} in {n} chunks to {outdir} in "
        f"{summary['timings']['wall_s']:.2f} s"
    )
    return EXIT_OK
