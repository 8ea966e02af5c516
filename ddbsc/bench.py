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
REST_SCENE = (
    "x 8 cubic Greville disks (length 1, radius 0.01), rest = 'initial', Material.rod of "
    "PyElastica's rods (rho A = 0.314, EA = 314, EI = 7.85e-3, damping 0.1 rho A), clamped: "
    "FixDisks([0, 1], 'xy') + ConstantRadii(), Gravity([0, -9.81]), implicit dt = 0.008, "
    "default grid, one batch"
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


#: The rest-shape strands' rod (``--rest initial``): PyElastica's rods of the same run
#: (density 1000, E = 1e6, radius 0.01, its damping constant 0.1 s^-1 on the velocity) as
#: per-length properties for :meth:`ddbsc.Material.rod`.
ROD = {"density": 1000.0, "youngs_modulus": 1e6, "damping_rate": 0.1}


def rod_properties(radius: float = RADIUS) -> dict:
    """``mass``, ``stretching``, ``bending``, ``damping`` per unit length of the :data:`ROD`.

    A solid round rod: ``A = pi r^2``, ``I = pi r^4 / 4``; PyElastica's damper scales the
    velocity by ``exp(-c dt)``, a force ``-c rho A v`` per length.
    """
    import math

    area, second = math.pi * radius**2, math.pi * radius**4 / 4.0
    rho_a = ROD["density"] * area
    return {
        "mass": rho_a,
        "stretching": ROD["youngs_modulus"] * area,
        "bending": ROD["youngs_modulus"] * second,
        "damping": ROD["damping_rate"] * rho_a,
    }


def rest_strands(n: int):
    """``n`` straight strands of length 1 (8 cubic disks at the Greville abscissae, radius
    0.01), roots spread over 0.5 and directions over 30 degrees about +x, as the zero-rest
    scene's; all of one length, so that one :meth:`Material.rod` fits every strand."""
    import numpy as np

    from .geometry.bspline import clamped_uniform_knots
    from .geometry.curve import DiskBSpline

    t = clamped_uniform_knots(DISKS, 3)
    greville = np.array([t[i + 1 : i + 4].mean() for i in range(DISKS)])
    s = (np.arange(n) + 0.5) / n - 0.5 if n > 1 else np.zeros(1)
    out = []
    for i in range(n):
        angle = np.radians(30.0 * s[i]) if n > 1 else 0.0
        root = np.array([0.5 * s[i], 0.0])
        xy = root + np.outer(LENGTH * greville, [np.cos(angle), np.sin(angle)])
        out.append(DiskBSpline(np.c_[xy, np.full(DISKS, RADIUS)], 3, t))
    return out


def strands_simulation(n: int, scheme: str = "implicit", rest=None, curves=None, **options):
    """The benchmark scene: ``n`` clamped strands under gravity as one batched Simulation.

    ``rest=None`` is the paper's energy on hair strands (:data:`MATERIAL`); ``rest="initial"``
    the rest-shape rods of :func:`rest_strands` with :func:`rod_properties` (the rods
    PyElastica times beside them). ``scheme`` and ``options`` (``rho_inf``, ``grid``, ...) go
    to :class:`Simulation`; ``curves`` replaces the scene's strands (a chunk of them).
    """
    from .dynamics.constraints import ConstantRadii, FixDisks
    from .dynamics.forces import Gravity
    from .dynamics.simulation import Simulation
    from .material import Material

    if curves is None:
        curves = _strand_curves(n) if rest is None else rest_strands(n)
    if rest is None:
        material = Material(**MATERIAL)
    else:
        material = Material.rod(curves[0], **rod_properties())
    return Simulation(
        curves,
        material,
        constraints=[FixDisks([0, 1], "xy"), ConstantRadii()],
        forces=[Gravity(GRAVITY)],
        scheme=scheme,
        dt=DT,
        rest=rest,
        **options,
    )


def strands_simulations(n: int, chunk: int | None = None, **options) -> list:
    """The benchmark scene as simulations of at most ``chunk`` strands each (default: one
    simulation), all on the grid of the whole batch, stepped one after another: what a run
    does with a large batch (:meth:`ddbsc.scenes.loader.Run.batches`)."""
    if chunk is None or n <= chunk:
        return [strands_simulation(n, **options)]
    from .assembly import default_grid

    whole = _strand_curves(n) if options.get("rest") is None else rest_strands(n)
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
    rest: str | None = None,
    chunk: int | None = None,
) -> dict:
    """Time the ddbsc scene (``rest``: see :func:`strands_simulation`); see the module
    docstring. ``chunk``: step the strands as simulations of at most that many
    (:func:`strands_simulations`)."""
    t0 = time.perf_counter()
    sims = strands_simulations(n, chunk, rest=rest)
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
        "scene": f"{n} {'strand' if n == 1 else 'strands'} {SCENE if rest is None else REST_SCENE}",
        "rest": rest,
        "newton_iterations_per_step": sim.newton_iterations / max(sim.state.step, 1),
        "chunks": len(sims),
    }


def pyelastica_cantilevers(
    n: int,
    *,
    elements: int = PYELASTICA_ELEMENTS,
    length: float = LENGTH,
    radius: float = RADIUS,
    density: float = 1000.0,
    youngs_modulus: float = 1e6,
    shear_modulus: float | None = None,
    gravity: tuple[float, float] = GRAVITY,
    dt: float | None = None,
    damping: dict | None = None,
    spacing: float = 0.02,
):
    """``n`` straight PyElastica rods along +x, clamped at x = 0, under gravity.

    The rods lie in the x-y plane (rod ``i`` at ``z = spacing i``), normal ``(0, 0, 1)``,
    clamped by ``OneEndFixedBC`` (node 0 and the first director), loaded by
    ``GravityForces`` and damped by ``AnalyticalLinearDamper(**damping)`` (default
    ``damping_constant=0.1``, the benchmark's). Used by :func:`pyelastica_strands` and the
    validation's comparison with PyElastica (``validation/studies/rest_pyelastica.py``).

    Parameters
    ----------
    n : int
        Number of rods.
    elements : int
        Elements per rod.
    length, radius, density, youngs_modulus : float
        Geometry and material of every rod (SI units, as PyElastica's).
    shear_modulus : float, optional
        Default ``youngs_modulus / 3`` (Poisson ratio 1/2).
    gravity : (float, float)
        The in-plane gravity vector.
    dt : float, optional
        Time step (default ``0.01 * length / elements``, the benchmark's).
    damping : dict, optional
        Keyword arguments of ``AnalyticalLinearDamper`` besides ``time_step``; ``{}`` for
        no damper at all.
    spacing : float
        Distance in z between neighbouring rods.

    Returns
    -------
    (system, rods, stepper, dt) or None
        The finalized ``BaseSystemCollection``, the list of ``CosseratRod``, a
        ``PositionVerlet`` stepper and the time step; None if PyElastica is not installed.
    """
    try:
        import elastica as ea
        import numpy as np
    except ImportError:
        return None

    class Rods(ea.BaseSystemCollection, ea.Constraints, ea.Forcing, ea.Damping):
        pass

    dt = 0.01 * length / elements if dt is None else dt
    damping = {"damping_constant": 0.1} if damping is None else damping
    shear = youngs_modulus / 3.0 if shear_modulus is None else shear_modulus
    system, rods = Rods(), []
    for i in range(n):
        rod = ea.CosseratRod.straight_rod(
            elements,
            np.array([0.0, 0.0, spacing * i]),
            np.array([1.0, 0.0, 0.0]),
            np.array([0.0, 0.0, 1.0]),
            length,
            radius,
            density,
            youngs_modulus=youngs_modulus,
            shear_modulus=shear,
        )
        system.append(rod)
        rods.append(rod)
        system.constrain(rod).using(
            ea.OneEndFixedBC, constrained_position_idx=(0,), constrained_director_idx=(0,)
        )
        system.add_forcing_to(rod).using(
            ea.GravityForces, acc_gravity=np.array([gravity[0], gravity[1], 0.0])
        )
        if damping:
            system.dampen(rod).using(ea.AnalyticalLinearDamper, time_step=dt, **damping)
    system.finalize()
    return system, rods, ea.PositionVerlet(), dt


def pyelastica_version() -> str:
    """The installed PyElastica's version, or ``"?"``."""
    try:
        from importlib.metadata import version

        return version("pyelastica")
    except Exception:
        return "?"


def pyelastica_strands(n: int, seconds: float = 3.0, elements: int = PYELASTICA_ELEMENTS):
    """Real-time factor of ``n`` clamped PyElastica rods under gravity, or None if absent.

    The rods are :func:`pyelastica_cantilevers` with the defaults (E = 1e6, density 1000,
    damping constant 0.1). Warm-up (Numba compilation) is not timed; the timed loop stops
    after about ``seconds`` of wall time.
    """
    import numpy as np

    t_setup = time.perf_counter()
    built = pyelastica_cantilevers(n, elements=elements)
    if built is None:
        return None
    system, rods, stepper, dt = built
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
    finite = bool(np.all(np.isfinite(rods[-1].position_collection)))
    return {
        "version": pyelastica_version(),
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
    "REST_SCENE",
    "ROD",
    "bench_strands",
    "peak_rss_mb",
    "pyelastica_cantilevers",
    "pyelastica_strands",
    "pyelastica_version",
    "rest_strands",
    "rod_properties",
    "strands_simulation",
    "strands_simulations",
]
