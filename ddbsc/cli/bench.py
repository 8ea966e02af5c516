"""``ddbsc bench strands``: time the engine on a batch of clamped strands (text or JSON).

The benchmark itself (the scene, the timing, PyElastica's equivalent) is :mod:`ddbsc.bench`.
"""

from __future__ import annotations

import argparse
import json
import math

from ..errors import DDBSCError
from .common import EXIT_OK

#: Largest values of the options: enough for any benchmark, small enough to end.
MAX_STRANDS, MAX_REPEATS, MAX_STEPS, MAX_WARMUP, MAX_PYELASTICA_S = (
    100_000,
    100,
    100_000,
    10_000,
    600,
)

HELP = "time the engine (bench strands --strands N)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The benchmark, its size and repeats, the output form and the PyElastica comparison."""
    parser.add_argument("what", choices=("strands",), help="the benchmark: strands")
    parser.add_argument("--strands", type=int, default=100, metavar="N", help="strands (100)")
    parser.add_argument("--repeats", type=int, default=5, metavar="R", help="timed blocks (5)")
    parser.add_argument("--steps", type=int, metavar="K", help="steps per block (auto: ~0.3 s)")
    parser.add_argument("--warmup", type=int, default=2, metavar="W", help="untimed steps (2)")
    parser.add_argument(
        "--rest",
        choices=("none", "initial"),
        default="none",
        help="none: the paper's energy (hair strands); initial: rest-shape rods "
        "(Material.rod of PyElastica's rods, rest = 'initial')",
    )
    parser.add_argument(
        "--chunk", type=int, metavar="S", help="step the strands as simulations of S (one)"
    )
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument(
        "--pyelastica",
        choices=("auto", "off"),
        default="auto",
        help="also time PyElastica on the equivalent scene when installed (auto)",
    )
    parser.add_argument(
        "--pyelastica-seconds", type=float, default=3.0, metavar="S", help="its timed wall (3)"
    )


def run(args: argparse.Namespace) -> int:
    """Run the benchmark and print its figures.

    Raises
    ------
    DDBSCError
        For out-of-range counts (exit code 2).
    """
    from .. import limits
    from ..bench import DISKS, bench_strands, pyelastica_strands

    if not (1 <= args.strands <= MAX_STRANDS and 1 <= args.repeats <= MAX_REPEATS):
        raise DDBSCError(
            f"bench: --strands must be 1 to {MAX_STRANDS}, --repeats 1 to {MAX_REPEATS}"
        )
    if not 0 <= args.warmup <= MAX_WARMUP:
        raise DDBSCError(f"bench: --warmup must be 0 to {MAX_WARMUP}")
    if args.steps is not None and not 1 <= args.steps <= MAX_STEPS:
        raise DDBSCError(f"bench: --steps must be 1 to {MAX_STEPS}")
    seconds = args.pyelastica_seconds
    if not (math.isfinite(seconds) and 0 < seconds <= MAX_PYELASTICA_S):
        raise DDBSCError(
            f"bench: --pyelastica-seconds must be a number > 0 and <= {MAX_PYELASTICA_S}, "
            f"got {seconds}"
        )
    if args.chunk is not None and not 1 <= args.chunk <= MAX_STRANDS:
        raise DDBSCError(f"bench: --chunk must be 1 to {MAX_STRANDS}")
    limits.check(
        limits.MEMORY,
        limits.MEMORY_BASE + limits.strand_memory(DISKS) * args.strands,
        f"bench: {args.strands} strands would need about {{value}} of memory",
        "time fewer strands",
    )
    rest = None if args.rest == "none" else args.rest
    result = bench_strands(
        args.strands, args.repeats, args.steps, args.warmup, rest=rest, chunk=args.chunk
    )
    pe = None
    if args.pyelastica == "auto":
        pe = pyelastica_strands(args.strands, seconds=args.pyelastica_seconds)
    if pe is not None:
        result["pyelastica_real_time_factor"] = pe["real_time_factor"]
        result["pyelastica"] = pe
    if args.json:
        print(json.dumps(result))
        return EXIT_OK
    r = result
    print(f"ddbsc bench strands: {r['scene']}")
    print(f"  grid per strand   {r['grid'][0]} x {r['grid'][1]}")
    print(
        f"  steps/s           {r['steps_per_second']:.4g}  (median of {r['repeats']} blocks of "
        f"{r['steps_per_repeat']} steps)"
    )
    print(f"  time per step     {duration(r['seconds_per_step'])}")
    print(f"  real-time factor  {r['real_time_factor']:.4g}x")
    if rest is not None:
        print(
            f"  Newton iterations {r['newton_iterations_per_step']:.3g} per step (beyond the first)"
        )
    print(f"  peak RSS          {r['peak_rss_mb']:.0f} MB")
    if pe is not None:
        print(
            f"PyElastica {pe['version']}: {pe['rods']} Cosserat rod(s) x {pe['elements']} "
            f"elements, clamped, gravity, PositionVerlet dt = {pe['dt']:.2g}"
        )
        print(f"  steps/s           {pe['steps_per_second']:.4g}")
        print(f"  real-time factor  {pe['real_time_factor']:.4g}x")
        ratio = r["real_time_factor"] / pe["real_time_factor"]
        print(f"ddbsc / PyElastica real-time factor: {ratio:.3g}")
    elif args.pyelastica == "auto":
        print('PyElastica: not installed (pip install "ddbsc[bench]"); not compared')
    return EXIT_OK


def duration(seconds: float) -> str:
    """A duration with a unit that keeps three significant digits readable (s, ms, us)."""
    if seconds >= 1:
        return f"{seconds:.3g} s"
    if seconds >= 1e-3:
        return f"{1e3 * seconds:.3g} ms"
    return f"{1e6 * seconds:.3g} us"
