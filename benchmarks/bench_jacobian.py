"""Timing of the compact Jacobian ``DiskBSpline.jacobian_local`` (a script, not a test).

Prints the median wall time over ``REPEATS`` runs (``timeit``) of

1. ``jacobian_local`` at 100,000 random ``(u, v)`` points of a 20-disk cubic curve;
2. the same at fixed 100,000 points for 10, 100 and 1000 disks, with the ratio
   ``t(N) / t(10)``: the cost per point is that of ``degree + 1`` disks, whatever N;
3. the dense ``jacobian`` at fewer points, for comparison (its cost grows with N).

Run with ``make bench`` or ``.venv/bin/python benchmarks/bench_jacobian.py [--quick]``.
"""

from __future__ import annotations

import argparse
import os
import timeit

import numpy as np

from ddbsc import DiskBSpline

REPEATS = 7
N_POINTS = 100_000
TARGET = 0.1  # seconds for 100k points on the 20-disk cubic curve


def wavy_curve(n_disks: int, degree: int = 3) -> DiskBSpline:
    """A valid stroke of ``n_disks`` control disks one unit apart, gently waving."""
    x = np.arange(n_disks, dtype=float)
    disks = np.column_stack([x, 0.5 * np.sin(x / 3.0), 0.2 + 0.05 * np.cos(x / 2.0)])
    return DiskBSpline(disks, degree=degree)


def timings(fn, repeats: int = REPEATS) -> tuple[float, float]:
    """Median and best wall time of ``repeats`` calls (the best is less sensitive to a busy
    machine)."""
    fn()  # warm up (allocations, caches)
    times = timeit.repeat(fn, number=1, repeat=repeats)
    return float(np.median(times)), float(min(times))


def random_points(curve: DiskBSpline, n: int, rng: np.random.Generator):
    return rng.uniform(*curve.domain, n), rng.uniform(-1.0, 1.0, n)


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer repeats (3)")
    args = parser.parse_args(argv)
    repeats = 3 if args.quick else REPEATS
    rng = np.random.default_rng(0)

    print(f"numpy {np.__version__}, {os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.2f}")
    print(f"median (and best) wall time of {repeats} runs (timeit, number=1)\n")

    curve = wavy_curve(20)
    u, v = random_points(curve, N_POINTS, rng)
    t20, best = timings(lambda: curve.jacobian_local(u, v), repeats)
    verdict = "OK" if t20 < TARGET else "SLOW"
    print(
        f"jacobian_local, 20-disk cubic, {N_POINTS:,} points: {t20 * 1e3:8.2f} ms  "
        f"(best {best * 1e3:.2f} ms; {t20 / N_POINTS * 1e9:.0f} ns/point; "
        f"target < {TARGET * 1e3:.0f} ms: {verdict})\n"
    )

    print(f"jacobian_local at {N_POINTS:,} fixed points (cubic), cost against N:")
    base = None
    for n in (10, 100, 1000):
        curve = wavy_curve(n)
        # The same points in parameter space for every N: the domain is [0, 1] each time.
        t, best = timings(lambda curve=curve: curve.jacobian_local(u, v), repeats)
        base = t if base is None else base
        print(
            f"  N = {n:5d}: {t * 1e3:8.2f} ms (best {best * 1e3:6.2f} ms)   "
            f"t(N)/t(10) = {t / base:5.2f}"
        )

    n_dense = 2_000
    print(f"\ndense jacobian at {n_dense:,} points (cubic), for comparison:")
    ud, vd = u[:n_dense], v[:n_dense]
    for n in (10, 100, 1000):
        curve = wavy_curve(n)
        t_dense = timings(lambda curve=curve: curve.jacobian(ud, vd), repeats)[0]
        t_local = timings(lambda curve=curve: curve.jacobian_local(ud, vd), repeats)[0]
        print(
            f"  N = {n:5d}: jacobian {t_dense * 1e3:8.2f} ms, "
            f"jacobian_local {t_local * 1e3:6.2f} ms  (dense / local = {t_dense / t_local:6.1f})"
        )


if __name__ == "__main__":
    main()
