"""Reference numbers of the engine, recorded once and compared by ``tests/scenes/test_golden.py``.

A restructuring of the code must not change any number the engine computes. This module
computes a fixed set of them through the public API only: M, D, K, forces, the inertia
term and energies on every kind of grid and both kernels, short runs of built-in scenes and
of every scheme variant, a batch of strands, a static solve, and the numbers of the quick
validation studies. ``tests/data/golden.npz`` holds what today's engine computes.

Regenerate it only for a change meant to alter numbers, and say so in the commit::

    PYTHONPATH=. .venv/bin/python tests/golden.py --write
"""

from __future__ import annotations

import dataclasses
import sys
from pathlib import Path

import numpy as np

from ddbsc import (
    ConstantRadii,
    DiskBSpline,
    FixEnds,
    Gravity,
    Material,
    Simulation,
    assemble,
    static_solve,
)
from ddbsc.assembly import Assembly as _Assembly
from ddbsc.assembly import AssemblyPlan, Grid, default_grid

PATH = Path(__file__).parent / "data" / "golden.npz"


def curves() -> dict[str, DiskBSpline]:
    """Curves of degrees 2 to 5, thin and fat, uniform and non-uniform knots."""
    x = np.linspace(0.0, 5.0, 6)
    wave = np.column_stack([x, 0.6 * np.sin(x), [0.3, 0.4, 0.5, 0.45, 0.35, 0.25]])
    fat = np.array([[0, 0, 0.3], [1, 0.2, 0.9], [2, -0.1, 1.0], [3, 0.3, 0.6], [4, 0, 0.2]])
    t = np.linspace(0.0, 1.0, 7)
    quartic = np.column_stack([3 * t, 0.8 * t**2 - 0.2 * t, 0.12 + 0.05 * np.cos(4 * t)])
    quartic_knots = [0, 0, 0, 0, 0, 0.3, 0.45, 1, 1, 1, 1, 1]
    quadratic = np.array([[0, 0, 0.1], [1, 0.5, 0.15], [2, 0.4, 0.12], [3, 0, 0.1], [4, 0.2, 0.1]])
    s = np.linspace(0.0, 1.0, 8)
    quintic = np.column_stack([4 * s, np.sin(3 * s), 0.05 + 0.02 * s])
    return {
        "wave": DiskBSpline(wave, 3),
        "fat": DiskBSpline(fat, 3),
        "quartic": DiskBSpline(quartic, 4, quartic_knots),
        "quadratic": DiskBSpline(quadratic, 2, [0, 0, 0, 0.2, 0.7, 2, 2, 2]),
        "quintic": DiskBSpline(quintic, 5),
    }


def materials() -> dict[str, Material]:
    return {
        "full": Material(mu=2.0, gamma=0.5, alpha=(3.0, 1.5), beta=(0.7, 0.3, 0.2)),
        "varying": Material(
            mu=lambda u, v: 1.0 + 0.5 * u + 0.1 * v,
            gamma=0.0,
            alpha=lambda u, v: 2.0 + np.sin(u),
            beta=(0.4, 0.0, lambda u, v: 0.2 + 0.1 * u * v),
        ),
    }


def grids(curve: DiskBSpline) -> dict[str, object]:
    return {
        "default": None,
        "uniform": (41, 11),
        "aligned": Grid.knot_aligned(curve.knots, 8, 9),
        "gauss56": Grid.gauss(curve.knots, 5, 6),
    }


def _field(u, v, t):
    return np.stack([np.cos(2.0 * u) + 0.3 * v, -1.0 + 0.5 * np.sin(3.0 * u) * v + t], axis=-1)


def assembly_numbers(out: dict) -> None:
    rng = np.random.default_rng(7)
    for cname, curve in curves().items():
        pdot = rng.standard_normal(3 * curve.n_disks)
        for mname, material in materials().items():
            if mname == "varying" and cname not in ("wave", "quartic"):
                continue
            for gname, grid in grids(curve).items():
                for kernel in ("numba", "numpy"):
                    if kernel == "numpy" and gname in ("uniform", "aligned"):
                        continue  # one kernel on finite-difference grids
                    if grid is None:  # the checked default, in this material
                        grid = default_grid(curve, material=material, kernel=kernel)
                    plan = AssemblyPlan(curve, material, grid, kernel=kernel)
                    asm = _Assembly(plan, curve.p)
                    key = f"asm/{cname}/{mname}/{gname}/{kernel}"
                    out[f"{key}/M"] = asm.M.toarray()
                    out[f"{key}/D"] = asm.D.toarray()
                    out[f"{key}/K"] = asm.K.toarray()
                    out[f"{key}/f_uniform"] = asm.distributed_force([0.3, -1.0])
                    out[f"{key}/f_field"] = asm.distributed_force(_field, 0.25)
                    out[f"{key}/gravity"] = asm.mass_projection(np.array([0.0, -9.81]))
                    lo, hi = curve.domain
                    out[f"{key}/point"] = asm.point_force(lo + 0.37 * (hi - lo), 0.4, [1.0, 2.0])
                    out[f"{key}/inertia"] = asm.inertia(pdot)
                    out[f"{key}/energies"] = np.array(
                        [asm.potential_energy(), asm.kinetic_energy(pdot)]
                    )
    # The one-call API on its default grid.
    asm = assemble(curves()["wave"], materials()["full"])
    out["assemble/wave/K"] = asm.K.toarray()


def _final(sim: Simulation, n: int) -> np.ndarray:
    state = sim.state
    for state in sim.run(n):  # noqa: B007 - the last state is wanted
        pass
    return np.concatenate(
        [state.p, state.velocity, [state.kinetic, state.potential, state.dissipated, state.work]]
    )


def simulation_numbers(out: dict) -> None:
    wave = curves()["wave"]
    material = Material(mu=2.0, gamma=0.5, alpha=(3.0, 1.5), beta=(0.7, 0.3, 0.2))
    base = {"constraints": [FixEnds()], "forces": [Gravity([0.0, -2.0])], "dt": 0.01}
    variants = {
        "implicit": {},
        "explicit": {"scheme": "explicit", "dt": 0.002},
        "implicit_paper": {"inertia": "paper"},
        "explicit_paper": {"scheme": "explicit", "inertia": "paper", "dt": 0.002},
        "extrapolate": {"mass": "extrapolate"},
        "uniform_grid": {"grid": (41, 11)},
        "numpy_kernel": {"kernel": "numpy"},
        "constant_radii": {"constraints": [FixEnds(), ConstantRadii()]},
        "velocity": {"velocity": 0.1 * np.sin(np.arange(18.0))},
    }
    for name, change in variants.items():
        sim = Simulation(wave, material, **(base | change))
        out[f"sim/{name}"] = _final(sim, 15)
    # A batch of strands of different shapes on one basis.
    x = np.arange(8.0)
    strands = [
        DiskBSpline(np.column_stack([x, 0.1 * k * x**1.2, np.full(8, 0.05)])) for k in range(4)
    ]
    for kernel in ("numba", "numpy"):
        sim = Simulation(
            strands,
            Material(mu=1.0, gamma=0.2, alpha=0.5, beta=20.0),
            constraints=[FixEnds("xyr")],
            forces=[Gravity([0.0, -9.8])],
            dt=0.008,
            kernel=kernel,
        )
        out[f"sim/batch/{kernel}"] = _final(sim, 10)
    eq = static_solve(
        wave, material, constraints=[FixEnds(), ConstantRadii()], forces=[Gravity([0.0, -2.0])]
    )
    out["static/wave"] = np.concatenate([eq.curve.p, [eq.iterations]])


SCENES = {"experiment-1": 10, "experiment-2": 10, "bow": 8, "hair": 10, "helical-band": 5}
#: Scenes recorded from a file of the tests: the paper's seven hand-drawn strands of ``hair``
#: (the built-in ``hair`` is a [[strands]] scene with a rest shape).
SOURCES = {"hair": Path(__file__).parent / "data" / "hair-fig8.toml"}


def scene_numbers(out: dict) -> None:
    from ddbsc.scenes import load_scene

    for name, steps in SCENES.items():
        run = load_scene(SOURCES.get(name, name)).runs[0]
        for i, (sim, members) in enumerate(run.batches()):
            out[f"scene/{name}/{i}"] = np.concatenate([_final(sim, steps), members])


#: Quick validation studies, with the parameters of the quick report.
STUDIES = ("stencil", "rest", "inertia", "balance", "modes", "sag", "damping", "table1")


def _numbers(value, prefix: str, out: dict) -> None:
    """Every number inside a study result, keyed by its path."""
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        for f in dataclasses.fields(value):
            _numbers(getattr(value, f.name), f"{prefix}.{f.name}", out)
    elif isinstance(value, dict):
        for k, v in value.items():
            _numbers(v, f"{prefix}[{k}]", out)
    elif isinstance(value, list | tuple):
        for i, v in enumerate(value):
            _numbers(v, f"{prefix}[{i}]", out)
    elif isinstance(value, np.ndarray) and value.dtype.kind in "fiu":
        out[prefix] = value.astype(float)
    elif isinstance(value, int | float | np.floating | np.integer) and not isinstance(value, bool):
        out[prefix] = np.array(float(value))


def validation_numbers(out: dict) -> None:
    from validation import report

    for section in report.SECTIONS:
        if section.key in STUDIES:
            _numbers(section.run(**report.QUICK[section.key]), f"validation/{section.key}", out)


def compute() -> dict[str, np.ndarray]:
    out: dict[str, np.ndarray] = {}
    assembly_numbers(out)
    simulation_numbers(out)
    scene_numbers(out)
    validation_numbers(out)
    return {k: np.asarray(v, dtype=float) for k, v in out.items()}


if __name__ == "__main__":
    if "--write" not in sys.argv[1:]:
        sys.exit("usage: python tests/golden.py --write   (overwrites tests/data/golden.npz)")
    PATH.parent.mkdir(exist_ok=True)
    numbers = compute()
    np.savez_compressed(PATH, **numbers)
    print(f"wrote {len(numbers)} arrays to {PATH} ({PATH.stat().st_size / 1e3:.0f} kB)")
