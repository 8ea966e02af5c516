"""Timing of the engine (a script, not a test): assembly and implicit steps.

Prints medians over ``REPEATS`` runs of

1. ``assemble`` (M, D, K) of an N-disk cubic curve on an 81 x 21 grid, N = 10, 50, 200,
   against a dense reference that builds the full analytic J at every node and forms
   the same sums with BLAS (``dense_assembly`` below; it agrees with the fast path to
   ~1e-15). Requirement: at N = 50 the fast assembly is >= 20x faster.
2. One implicit ``Simulation.step`` (FixEnds, gravity, default grid) for N = 10, 50, 200,
   with ``t(200) / t(50)``, beside the same step on the paper's finite-difference grid
   (``finite_difference_grid``), timed interleaved. ConstantRadii too: free radii contract
   under the tension and reach zero within the ~40 steps timed (docs/math.md, "Free radii
   contract"). Target: <= 5 (the cost should grow about linearly in N; the default grid has
   4 Gauss points per knot span, at least 20 along u).

Run with ``.venv/bin/python benchmarks/bench_engine.py [--quick] [--profile]``.
"""

from __future__ import annotations

import argparse
import cProfile
import os
import pstats
import timeit

import numpy as np

from ddbsc import ConstantRadii, DiskBSpline, FixEnds, Gravity, Material, Simulation, assemble
from ddbsc.assembly import (
    Assembly,
    AssemblyPlan,
    default_grid,
    difference_matrix,
    finite_difference_grid,
    trapezoid_weights,
)

REPEATS = 7
GRID = (81, 21)
SIZES = (10, 50, 200)
MATERIAL = Material(mu=1.0, gamma=0.5, alpha=1.0, beta=0.1)
SPEEDUP_TARGET = 20.0
SCALING_TARGET = 5.0
STEPS = 5  # consecutive steps timed together


def wavy_curve(n_disks: int, degree: int = 3) -> DiskBSpline:
    """A valid stroke of ``n_disks`` control disks one unit apart, gently waving."""
    x = np.arange(n_disks, dtype=float)
    disks = np.column_stack([x, 0.5 * np.sin(x / 3.0), 0.2 + 0.05 * np.cos(x / 2.0)])
    return DiskBSpline(disks, degree=degree)


def dense_assembly(curve: DiskBSpline, material: Material, nu: int, nv: int):
    """M, D, K from the dense J (nu, nv, 2, 3N) with dense difference matrices."""
    u = np.linspace(*curve.domain, nu)
    v = np.linspace(-1.0, 1.0, nv)
    du, dv = u[1] - u[0], v[1] - v[0]
    uu, vv = np.meshgrid(u, v, indexing="ij")
    jac = curve.jacobian(uu, vv)
    d_u = [difference_matrix(nu, du, k) for k in range(3)]
    d_v = [difference_matrix(nv, dv, k) for k in range(3)]
    w = np.outer(trapezoid_weights(nu, du), trapezoid_weights(nv, dv))

    def deriv(a, b):
        x = jac if b == 0 else np.einsum("vw,iwkl->ivkl", d_v[b], jac)
        return x if a == 0 else np.einsum("ij,jvkl->ivkl", d_u[a], x)

    def gram(x, name):
        dens = np.broadcast_to(material.density(name, uu, vv), (nu, nv)) * w
        y = (x * np.sqrt(dens)[:, :, None, None]).reshape(-1, x.shape[-1])
        return y.T @ y

    m, d = gram(jac, "mu"), gram(jac, "gamma")
    k = sum(
        gram(deriv(a, b), name)
        for a, b, name in (
            (1, 0, "alpha11"),
            (0, 1, "alpha22"),
            (2, 0, "beta11"),
            (1, 1, "beta12"),
            (0, 2, "beta22"),
        )
    )
    return m, d, k


def median_time(fn, repeats: int, number: int = 1) -> float:
    """Median over ``repeats`` of the mean time of ``number`` consecutive calls."""
    fn()  # warm up
    return float(np.median(timeit.repeat(fn, number=number, repeat=repeats))) / number


def bench_assembly(repeats: int) -> dict[int, tuple[float, float]]:
    print(f"1. assembly of M, D, K, cubic, {GRID[0]} x {GRID[1]} grid")
    print("   assemble: from scratch (plan + matrices); step: matrices from a kept plan, as at")
    print("   every time step of a Simulation")
    head = (
        f"{'N':>6} {'assemble':>10} {'step':>8} {'dense [ms]':>11} {'speedup':>15} {'rel diff':>9}"
    )
    print(head)
    out = {}
    for n in SIZES:
        curve = wavy_curve(n)
        plan = AssemblyPlan(curve, MATERIAL, GRID)
        # Interleaved, so that all three see the same load of the shared machine.
        triples = [
            (
                median_time(lambda c=curve: assemble(c, MATERIAL, GRID), 3),
                median_time(lambda c=curve, pl=plan: Assembly(pl, c.p), 3),
                median_time(lambda c=curve: dense_assembly(c, MATERIAL, *GRID), 1),
            )
            for _ in range(max(3, repeats // 2))
        ]
        full, fast, dense = np.median(triples, axis=0)
        asm = assemble(curve, MATERIAL, GRID)
        ref = dense_assembly(curve, MATERIAL, *GRID)
        diff = max(
            np.abs(getattr(asm, name).toarray() - r).max() / np.abs(r).max()
            for name, r in zip("MDK", ref, strict=True)
        )
        out[n] = (fast, dense)
        ratios = f"{dense / full:5.1f}x / {dense / fast:5.1f}x"
        print(
            f"{n:6d} {full * 1e3:10.2f} {fast * 1e3:8.2f} {dense * 1e3:11.2f} {ratios:>15} "
            f"{diff:9.1e}"
        )
    speedup = out[50][1] / out[50][0]
    verdict = "OK" if speedup >= SPEEDUP_TARGET else "MISSED"
    print(
        f"target: N = 50 at least {SPEEDUP_TARGET:.0f}x faster (per-step assembly): "
        f"{speedup:.1f}x, {verdict}\n"
    )
    return out


def make_simulation(n: int, grid=None) -> Simulation:
    return Simulation(
        wavy_curve(n),
        MATERIAL,
        constraints=[FixEnds(), ConstantRadii()],
        forces=[Gravity([0.0, -1.0])],
        scheme="implicit",
        dt=0.005,
        grid=grid,
    )


def bench_steps(repeats: int) -> dict[int, float]:
    print(
        f"2. one implicit step (FixEnds, ConstantRadii, gravity), {STEPS} a run: the default "
        "(Gauss) grid, and beside it the paper's finite-difference scheme (finite_difference_grid)"
    )
    print(
        f"{'N':>6} {'grid':>10} {'step [ms]':>11} {'us/point':>9} "
        f"{'FD grid':>10} {'FD step [ms]':>13} {'FD / default':>13}"
    )
    out, nodes = {}, {}
    for n in SIZES:
        sim = make_simulation(n)
        fd_grid = finite_difference_grid(sim.state.curve)
        fd = make_simulation(n, fd_grid)
        times, fd_times = [], []
        for _ in range(repeats):  # interleaved, so that both see the same load
            times.append(median_time(sim.step, 1, STEPS))
            fd_times.append(median_time(fd.step, 1, STEPS))
        out[n], fd_time = float(np.median(times)), float(np.median(fd_times))
        grid = default_grid(sim.state.curve)
        nodes[n] = grid.shape[0] * grid.shape[1]
        shown, fd_shown = ("x".join(map(str, g.shape)) for g in (grid, fd_grid))
        print(
            f"{n:6d} {shown:>10} {out[n] * 1e3:11.2f} {out[n] / nodes[n] * 1e6:9.2f} "
            f"{fd_shown:>10} {fd_time * 1e3:13.2f} {fd_time / out[n]:13.1f}"
        )
    ratio = out[200] / out[50]
    verdict = "OK" if ratio <= SCALING_TARGET else "MISSED"
    print(
        f"target: t(200) / t(50) <= {SCALING_TARGET:.0f}: {ratio:.2f}, {verdict} "
        f"(the default grid grows with N: point ratio {nodes[200] / nodes[50]:.2f}; "
        f"load average now {os.getloadavg()[0]:.2f})\n"
    )
    return out


def profile_step(n: int, steps: int = 20) -> None:
    sim = make_simulation(n)
    prof = cProfile.Profile()
    prof.runcall(lambda: [sim.step() for _ in range(steps)])
    print(f"profile of {steps} implicit steps, N = {n} (cumulative, top 15)")
    pstats.Stats(prof).sort_stats("cumulative").print_stats(15)


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer repeats (3)")
    parser.add_argument("--profile", action="store_true", help="cProfile the N = 200 step")
    args = parser.parse_args(argv)
    repeats = 3 if args.quick else REPEATS
    print(f"numpy {np.__version__}, {os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.2f}")
    print(f"medians of {repeats} runs (timeit, number=1)\n")
    bench_assembly(repeats)
    steps = bench_steps(repeats)
    if args.profile or steps[200] / steps[50] > SCALING_TARGET:
        profile_step(200)


if __name__ == "__main__":
    main()
