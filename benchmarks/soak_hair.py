"""Soak run: many hair strands under a sinusoidal wind for a long time, checked at every step.

Runs the built-in ``hair`` scene (several strands fixed at the root under gravity and a
sinusoidal gust) for ``--steps`` steps without writing any output, stepping the strands as
``ddbsc run`` does (batched; ``--per-strand`` for one Simulation each), and checks every
state of every strand for non-finite coordinates, velocities, energies and radii. Every
``--check-every`` steps the full curves are also rebuilt and validated (envelope and radii, what
DiskBSpline accepts). Without a ``hair`` scene, the same kind of scene is built with the API.

It prints the peak resident memory (``resource.getrusage``) at the start, after the first
tenth of the run and at the end, the speed in steps per second, and ends with ``PASS`` or
``FAIL`` (exit code 0 or 1). FAIL means a non-finite value, an engine error, or peak memory
growing by more than ``--max-rss-growth`` MiB after the first tenth (a leak).

    .venv/bin/python benchmarks/soak_hair.py              # 10,000 steps
    .venv/bin/python benchmarks/soak_hair.py --steps 500  # a quick check
"""

from __future__ import annotations

import argparse
import math
import platform
import resource
import sys
import time

import numpy as np

import ddbsc
from ddbsc import (
    ConstantRadii,
    DDBSCError,
    DiskBSpline,
    Distributed,
    FixDisks,
    Gravity,
    Material,
    Simulation,
    sinusoid,
)


def peak_rss_mib() -> float:
    """Peak resident set size of this process so far, in MiB."""
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return peak / 2**20 if platform.system() == "Darwin" else peak / 2**10  # bytes vs KiB


def api_hair(n_strands: int = 7) -> tuple[str, list[Simulation]]:
    """Strands hanging from a head, first two disks clamped, under gravity and a gust."""
    material = Material(mu=1, gamma=3, alpha=1, beta=6)
    wind = Distributed([5000.0, 0.0], scale=sinusoid(0.7, 0.5, 0.5, -math.pi / 2))
    forces = [Gravity([0.0, -2500.0]), wind]
    sims = []
    for k in range(n_strands):
        x0 = 380.0 + 240.0 * k / max(n_strands - 1, 1)
        y = np.array([770.0, 734.0, 662.0, 555.0, 447.0, 375.0, 340.0])
        disks = np.column_stack([np.full(7, x0), y, np.linspace(6.0, 2.5, 7)])
        sims.append(
            Simulation(
                DiskBSpline(disks, degree=3),
                material,
                constraints=[FixDisks([0, 1], "xyr"), ConstantRadii()],
                forces=forces,
                dt=0.02,
                grid=(41, 7),
            )
        )
    return f"Python API hair ({n_strands} strands)", sims


def scene_hair(name: str, steps: int, per_strand: bool):
    """A label and the simulations of a built-in scene, or None if there is no such scene.

    By default the strands are stepped as ``ddbsc run`` steps them (strands that share knots,
    degree and material form one batched simulation); ``per_strand`` gives one each.
    """
    from ddbsc.scenes import builtin_scenes, load_scene

    if name not in builtin_scenes():
        return None
    run = load_scene(name, {"simulation.steps": steps}).runs[0]
    if per_strand or not hasattr(run, "batches"):
        sims, how = run.simulations(), "one simulation per strand"
    else:
        sims = [sim for sim, _ in run.batches()]
        how = f"{len(sims)} batched simulation{'s' * (len(sims) > 1)}, as `ddbsc run` steps them"
    return f"built-in scene {name!r} ({len(run.bodies)} strands, {how})", sims, len(run.bodies)


def validate_curves(state) -> None:
    """Rebuild the curve(s) of a state; raises CurveError if one is not valid."""
    curves = getattr(type(state), "curves", None)
    if curves is not None:
        state.curves  # noqa: B018 - a batched state: every strand
    else:
        state.curve  # noqa: B018 - validates the envelope and the radii


def bad_values(state) -> str | None:
    """What is not finite in a state, or None."""
    if not np.all(np.isfinite(state.p)):
        return f"coordinate {int(np.flatnonzero(~np.isfinite(state.p))[0])} is not finite"
    if not np.all(np.isfinite(state.velocity)):
        return "a velocity is not finite"
    for key in ("kinetic", "potential", "dissipated", "work"):
        if not math.isfinite(getattr(state, key)):
            return f"{key} energy is not finite"
    if np.any(state.p[2::3] <= 0):
        return "a radius is not positive"
    return None


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--steps", type=int, default=10_000, help="steps (default 10000)")
    parser.add_argument("--scene", default="hair", help="built-in scene to soak (default hair)")
    parser.add_argument("--api", action="store_true", help="use the Python API scene instead")
    parser.add_argument(
        "--per-strand", action="store_true", help="one Simulation per strand, not batched"
    )
    parser.add_argument(
        "--check-every",
        type=int,
        default=100,
        metavar="K",
        help="also rebuild and validate every curve every K steps (default 100)",
    )
    parser.add_argument(
        "--max-rss-growth",
        type=float,
        default=100.0,
        metavar="MIB",
        help="FAIL if peak RSS grows more than this after the first tenth",
    )
    args = parser.parse_args(argv)
    if args.steps < 1 or args.check_every < 1:
        parser.error("--steps and --check-every must be >= 1")

    rss_start = peak_rss_mib()
    built = None if args.api else scene_hair(args.scene, args.steps, args.per_strand)
    if built is None:
        label, sims = api_hair()
        built = label, sims, len(sims)
    label, sims, n_strands = built
    print(f"ddbsc {ddbsc.__version__}, numpy {np.__version__}, python {platform.python_version()}")
    print(f"soak: {label}, dt = {sims[0].dt}, {args.steps} steps")
    print(f"peak RSS at start: {rss_start:.1f} MiB (after building: {peak_rss_mib():.1f} MiB)")

    failure = None
    tenth = max(1, args.steps // 10)
    rss_tenth = None
    step = 0
    lo = hi = None
    t0 = time.perf_counter()
    try:
        for step in range(1, args.steps + 1):
            states = [sim.step() for sim in sims]
            for i, state in enumerate(states):
                bad = bad_values(state)
                if bad:
                    failure = f"step {step}, simulation {i}: {bad}"
                    break
            if failure:
                break
            if step % args.check_every == 0:
                for state in states:
                    validate_curves(state)
            energy = sum(s.energy for s in states)
            lo, hi = (energy, energy) if lo is None else (min(lo, energy), max(hi, energy))
            if step == tenth:
                rss_tenth = peak_rss_mib()
            if step % tenth == 0:
                rate = step / (time.perf_counter() - t0)
                tip = max(float(np.abs(s.p).max()) for s in states)
                print(
                    f"  step {step:>6}  t = {states[0].time:8.3f} s  {rate:7.1f} steps/s  "
                    f"energy {energy:12.5g}  max |coordinate| {tip:8.1f}  "
                    f"peak RSS {peak_rss_mib():.1f} MiB",
                    flush=True,
                )
    except DDBSCError as err:
        failure = f"step {step}: {type(err).__name__}: {err}"
    wall = time.perf_counter() - t0
    done = step if failure is None else step - 1
    rss_end = peak_rss_mib()
    growth = rss_end - (rss_tenth if rss_tenth is not None else rss_end)
    if failure is None and growth > args.max_rss_growth:
        failure = f"peak RSS grew {growth:.1f} MiB after the first tenth (leak?)"

    print(f"peak RSS at end: {rss_end:.1f} MiB (growth after the first tenth: {growth:.1f} MiB)")
    print(
        f"{done} steps of {n_strands} strands in {wall:.1f} s: {done / wall:.1f} steps/s, "
        f"{n_strands * done / wall:.1f} strand-steps/s"
    )
    if lo is not None:
        print(f"total energy stayed in [{lo:.6g}, {hi:.6g}]")
    if failure:
        print(f"FAIL: {failure}")
        return 1
    print(f"PASS: {args.steps} steps, every state finite, radii positive, curves valid")
    return 0


if __name__ == "__main__":
    sys.exit(main())
