"""The strands benchmark: steps per second of a batch of clamped strands under gravity.

:func:`bench_strands` is what ``ddbsc bench strands`` prints (the command is
:mod:`ddbsc.cli.bench`).

The scene: ``N`` strands from :func:`ddbsc.scenes.hair.hair_strands` (length 1, 8 cubic control
disks, constant radius 0.01, roots spread over 0.5, growing sideways like cantilevers),
clamped at the root by ``FixDisks([0, 1], "xy")`` with ``ConstantRadii()``, densities
:data:`MATERIAL`, under
``Gravity([0, -9.81])``, stepped by the implicit scheme with ``dt = 0.008`` on the default
grid, all strands as one batch (one block-diagonal system).

The figures: the median steps per second over ``repeats`` timed blocks (after warm-up
steps), the real-time factor ``dt * steps/s`` (simulated seconds per wall second) and the
peak resident memory of the process (``resource.getrusage``), measured before anything
else runs.

When PyElastica is installed (the ``bench`` extra) the same run also times the equivalent
PyElastica scene: ``N`` Cosserat rods of 20 elements (length 1, radius 0.01), one end
clamped (``OneEndFixedBC``), under gravity, with a little analytical damping, stepped by
``PositionVerlet`` at ``dt = 0.01 * element length`` (explicit stepping needs it), for a
bounded wall time.
"""

from __future__ import annotations

import resource
import statistics
import sys
import time

DT = 0.008
DISKS = 8
LENGTH = 1.0
RADIUS = 0.01
GRAVITY = (0.0, -9.81)
SCENE = (
    "x 8 cubic disks (length 1), clamped: FixDisks([0, 1], 'xy') + ConstantRadii(), "
    "Gravity([0, -9.81]), implicit dt = 0.008, default grid, one batch"
)
PYELASTICA_ELEMENTS = 20
#: Densities of the strands. Bending beta = 20: with beta = 2 the tension alpha (which
#: contracts, see docs/math.md) folds strands into near-cusps (|c'| down to 1e-4
#: within 0.2 s), a state where every discretization gives a different trajectory; with
#: beta = 20 they droop and settle, and the default grid agrees with an 8 x 6 Gauss rule
#: to 4e-11 after 150 steps.
MATERIAL = {"mu": 1.0, "gamma": 0.5, "alpha": 5.0, "beta": 20.0}


def peak_rss_mb() -> float:
    """Peak resident memory of this process in MB (ru_maxrss: KB on Linux, bytes on macOS)."""
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return peak / 2**20 if sys.platform == "darwin" else peak / 1024


def strands_simulation(n: int, scheme: str = "implicit", curves=None, **options):
    """The benchmark scene: ``n`` clamped strands under gravity as one batched Simulation.

    ``scheme`` and ``options`` (``rho_inf``, ``grid``, ...) go to :class:`Simulation`;
    ``curves`` replaces the scene's strands (a chunk of them).
    """
    from .dynamics.constraints import ConstantRadii, FixDisks
    from .dynamics.forces import Gravity
    from .dynamics.simulation import Simulation
    from .material import Material

    curves = _strand_curves(n) if curves is None else curves
    material = Material(**MATERIAL)
    return Simulation(
        curves,
        material,
        constraints=[FixDisks([0, 1], "xy"), ConstantRadii()],
        forces=[Gravity(GRAVITY)],
        scheme=scheme,
        dt=DT,
        **options,
    )


def strands_simulations(n: int, chunk: int | None = None, **options) -> list:
    """The benchmark scene as simulations of at most ``chunk`` strands each (default: one
    simulation), all on the grid of the whole batch, stepped one after another: what a run
    does with a large batch (:meth:`ddbsc.scenes.loader.Run.batches`)."""
    if chunk is None or n <= chunk:
        return [strands_simulation(n, **options)]
    from .assembly import default_grid

    whole = _strand_curves(n)
    grid = default_grid(whole)
    return [
        strands_simulation(n, curves=whole[lo : lo + chunk], grid=grid, **options)
        for lo in range(0, n, chunk)
    ]


def _strand_curves(n: int):
    from .scenes.hair import hair_strands

    return hair_strands(
        n,
        length=LENGTH,
        disks=DISKS,
        spread=0.5 if n > 1 else 0.0,
        radius=RADIUS,
        direction=0.0,
        fan=30.0 if n > 1 else 0.0,
        taper=1.0,
    )


def _timed(step, repeats: int, steps: int | None, warmup: int, target_s: float) -> dict:
    """Median steps/s of ``repeats`` blocks of ``steps`` calls (auto: ~target_s a block)."""
    for _ in range(warmup):
        step()
    if steps is None:
        t0 = time.perf_counter()
        step()
        once = time.perf_counter() - t0
        steps = max(1, round(target_s / max(once, 1e-9)))
    rates = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(steps):
            step()
        rates.append(steps / (time.perf_counter() - t0))
    return {"steps_per_second": statistics.median(rates), "repeats": repeats, "steps": steps}


def bench_strands(
    n: int,
    repeats: int = 5,
    steps: int | None = None,
    warmup: int = 2,
    target_s: float = 0.3,
    chunk: int | None = None,
) -> dict:
    """Time the ddbsc scene; see the module docstring. ``chunk``: step the strands as
    simulations of at most that many (:func:`strands_simulations`)."""
    t0 = time.perf_counter()
    sims = strands_simulations(n, chunk)
    sim = sims[0]
    setup = time.perf_counter() - t0

    def step():
        for s in sims:
            s.step()

    timing = _timed(step, repeats, steps, warmup, target_s)
    rate = timing["steps_per_second"]
    return {
        "strands": n,
        "disks": DISKS,
        "dt": DT,
        "grid": list(sim.plan.grid.shape),
        "steps_per_second": rate,
        "seconds_per_step": 1.0 / rate,
        "real_time_factor": DT * rate,
        "peak_rss_mb": peak_rss_mb(),
        "setup_s": setup,
        "repeats": timing["repeats"],
        "steps_per_repeat": timing["steps"],
        "steps_taken": warmup + (steps is None) + timing["repeats"] * timing["steps"],
        "scene": f"{n} {'strand' if n == 1 else 'strands'} {SCENE}",
        "chunks": len(sims),
    }


def pyelastica_strands(n: int, seconds: float = 3.0, elements: int = PYELASTICA_ELEMENTS):
    """Real-time factor of ``n`` clamped PyElastica rods under gravity, or None if absent.

    Warm-up (Numba compilation) is not timed; the timed loop stops after about
    ``seconds`` of wall time.
    """
    try:
        import elastica as ea
        import numpy as np
    except ImportError:
        return None

    class Rods(ea.BaseSystemCollection, ea.Constraints, ea.Forcing, ea.Damping):
        pass

    dl = LENGTH / elements
    dt = 0.01 * dl
    t_setup = time.perf_counter()
    system = Rods()
    for i in range(n):
        rod = ea.CosseratRod.straight_rod(
            elements,
            np.array([0.0, 0.0, 0.02 * i]),
            np.array([1.0, 0.0, 0.0]),
            np.array([0.0, 0.0, 1.0]),
            LENGTH,
            RADIUS,
            1000.0,
            youngs_modulus=1e6,
            shear_modulus=1e6 / 3.0,
        )
        system.append(rod)
        system.constrain(rod).using(
            ea.OneEndFixedBC, constrained_position_idx=(0,), constrained_director_idx=(0,)
        )
        system.add_forcing_to(rod).using(
            ea.GravityForces, acc_gravity=np.array([GRAVITY[0], GRAVITY[1], 0.0])
        )
        system.dampen(rod).using(ea.AnalyticalLinearDamper, damping_constant=0.1, time_step=dt)
    system.finalize()
    stepper = ea.PositionVerlet()
    t = 0.0
    for _ in range(10):  # compiles the kernels
        t = stepper.step(system, t, dt)
    setup = time.perf_counter() - t_setup
    block, taken = 20, 0
    t0 = time.perf_counter()
    while True:
        for _ in range(block):
            t = stepper.step(system, t, dt)
        taken += block
        wall = time.perf_counter() - t0
        if not wall < seconds:  # also ends for a NaN
            break
        block = min(2 * block, 2000)
    finite = bool(np.all(np.isfinite(rod.position_collection)))
    try:
        from importlib.metadata import version

        ver = version("pyelastica")
    except Exception:
        ver = "?"
    return {
        "version": ver,
        "rods": n,
        "elements": elements,
        "dt": dt,
        "steps_per_second": taken / wall,
        "real_time_factor": taken * dt / wall,
        "wall_per_0.008_s_ms": 1000.0 * wall / (taken * dt) * 0.008,
        "setup_s": setup,
        "finite": finite,
    }


__all__ = [
    "bench_strands",
    "peak_rss_mb",
    "pyelastica_strands",
    "strands_simulation",
    "strands_simulations",
]
