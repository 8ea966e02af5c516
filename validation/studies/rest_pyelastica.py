"""Section "rest_pyelastica": the rod released from horizontal under gravity beside PyElastica's
Cosserat rod (:func:`ddbsc.bench.pyelastica_cantilevers`), tip trajectory and settled shape,
both against the gravity elastica.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ddbsc import (
    Gravity,
    Material,
    Simulation,
)

from ..common import (
    _figure,
    _labels,
    _save,
    clamp,
    fit_order,
    fmt,
    md_table,
    straight_strand,
)
from ..references import elastica_reference

# -- 3. against PyElastica -------------------------------------------------------------------
#: The rod of the PyElastica comparison: SI units, a steel-like thin rod of aspect 100
#: (q L^3 / EI = 1.962 under gravity).
PE_ROD = {"length": 1.0, "radius": 0.01, "density": 1000.0, "youngs_modulus": 2e8}


GRAVITY = 9.81


def rod_constants(rod: dict = PE_ROD) -> dict:
    """``rho_a, ea, ei`` of a solid round rod ``{length, radius, density, youngs_modulus}``."""
    r = rod["radius"]
    area, second = np.pi * r**2, np.pi * r**4 / 4.0
    return {
        "rho_a": rod["density"] * area,
        "ea": rod["youngs_modulus"] * area,
        "ei": rod["youngs_modulus"] * second,
    }


@dataclass
class PyElasticaStudy:
    """The rod released from horizontal under gravity: ddbsc beside PyElastica.

    Attributes
    ----------
    version : str or None
        PyElastica's version; None if it is not installed (nothing else is then set).
    rows : list
        ``[code, discretisation, max trajectory difference / L (against the finest
        PyElastica), settled-tip error against the elastica / L, wall s]``.
    trajectories : dict of str to ndarray
        Per run label, shape (k, 3): t, tip x, tip y over ``duration``.
    settled : dict of str to ndarray
        Per run label, the settled centreline, shape (m, 2); ``"elastica"`` the reference.
    settled_errors : dict of str to float
        Settled-tip error against the gravity elastica / L per run label.
    trajectory_difference : float
        Largest |tip_ddbsc - tip_PyElastica| / L over ``duration``, against the run of the
        most elements.
    settled_difference : float
        |settled tip ddbsc - settled tip PyElastica (most elements)| / L.
    """

    version: str | None
    rows: list = field(default_factory=list)
    trajectories: dict = field(default_factory=dict)
    settled: dict = field(default_factory=dict)
    settled_errors: dict = field(default_factory=dict)
    trajectory_difference: float | None = None
    settled_difference: float | None = None
    pe_order: float | None = None
    ddbsc_label: str = ""
    params: dict = field(default_factory=dict)

    def to_markdown(self) -> str:
        if self.version is None:
            return 'PyElastica is not installed (`pip install "ddbsc[bench]"`): not run.'
        p = self.params
        lines = [
            f"A rod of length {fmt(p['length'])} m, radius {fmt(p['radius'])} m, density "
            f"{fmt(p['density'])} kg/m^3, E = {fmt(p['youngs_modulus'])} Pa (rho A = "
            f"{fmt(p['rho_a'])}, EA = {fmt(p['ea'])}, EI = {fmt(p['ei'])}; q L^3 / EI = "
            f"{fmt(p['rho_a'] * GRAVITY / p['ei'])}), clamped at x = 0, released at rest from "
            f"horizontal under gravity 9.81. ddbsc: {p['ddbsc']}. PyElastica "
            f"{self.version}: `CosseratRod.straight_rod`, `OneEndFixedBC` (node 0 and the first "
            f"director), `GravityForces`, `PositionVerlet` at dt = {fmt(p['pe_dt'])} "
            "(`ddbsc.bench.pyelastica_cantilevers`). Both damp the velocity at the same rate: "
            f"PyElastica's `AnalyticalLinearDamper(uniform_damping_constant=c)`, ddbsc's "
            f"`damping = c rho A`; c = {fmt(p['damping'])} s^-1 for the trajectory over "
            f"{fmt(p['duration'])} s, c = {fmt(p['settle_damping'])} s^-1 (near critical) for "
            f"{fmt(p['settle'])} s for the settled shape, which is compared with the gravity "
            "elastica EI theta'' + q (L - s) cos(theta) = 0 (`solve_bvp`).",
            "",
            md_table(
                [
                    "code",
                    "discretisation",
                    "trajectory diff. / L",
                    "settled tip error / L",
                    "wall (s)",
                ],
                self.rows,
            ),
            "",
            f"The tip trajectories of ddbsc and of PyElastica at its finest grid differ by at "
            f"most {fmt(self.trajectory_difference)} L over {fmt(p['duration'])} s, the settled "
            f"tips by {fmt(self.settled_difference)} L. ddbsc's settled tip is "
            f"{fmt(self.settled_errors[self.ddbsc_label])} L from the elastica. Most of the "
            "difference is PyElastica's: its clamp fixes the director of the whole first "
            "element, and its bending couples live at the element junctions, so its rod bends "
            "as if clamped about half an element further out; its settled tip moves toward "
            "the elastica at first order in the element length",
        ]
        if self.pe_order is not None:
            lines[-1] += f" (fitted order {fmt(self.pe_order)})"
        lines[-1] += (
            ". Its shear and rotary inertia matter at (r / L)^2 = "
            f"{fmt((p['radius'] / p['length']) ** 2)} only. The trajectory difference follows "
            "from the same stiffer clamp: PyElastica's rod swings a little less far and a "
            "little faster."
        )
        return "\n".join(lines)

    def plot(self, outdir: Path) -> list[Path]:
        if self.version is None:
            return []
        outdir = Path(outdir)
        fig, ax = _figure()
        for label, tr in self.trajectories.items():
            style = "-" if label.startswith("ddbsc") else "--"
            ax.plot(tr[:, 0], tr[:, 2], style, label=f"{label}: tip y")
        _labels(ax, "t (s)", "tip y (m)", "Released from horizontal: tip trajectory")
        first = _save(fig, ax, outdir / "rest_pyelastica_trajectory.png")
        fig, ax = _figure()
        for label, xy in self.settled.items():
            if label == "elastica":
                ax.plot(xy[:, 0], xy[:, 1], "k-", lw=3, alpha=0.3, label="elastica (solve_bvp)")
            else:
                ax.plot(xy[:, 0], xy[:, 1], "-" if label.startswith("ddbsc") else "--", label=label)
        ax.set_aspect("equal")
        _labels(ax, "x (m)", "y (m)", "Settled shape under gravity")
        second = _save(fig, ax, outdir / "rest_pyelastica_settled.png")
        return [first, second]


def _pyelastica_run(elements: int, dt: float, damping: float, duration: float, every: float):
    """Tip history (t, x, y) and final centreline of a PyElastica run, and its wall time."""
    from ddbsc.bench import pyelastica_cantilevers

    t0 = time.perf_counter()
    system, rods, stepper, dt = pyelastica_cantilevers(
        1,
        elements=elements,
        length=PE_ROD["length"],
        radius=PE_ROD["radius"],
        density=PE_ROD["density"],
        youngs_modulus=PE_ROD["youngs_modulus"],
        gravity=(0.0, -GRAVITY),
        dt=dt,
        damping={"uniform_damping_constant": damping},
    )
    rod, t = rods[0], 0.0
    stride = max(1, round(every / dt))
    history = [(0.0, *rod.position_collection[:2, -1])]
    for k in range(1, round(duration / dt) + 1):
        t = stepper.step(system, t, dt)
        if k % stride == 0:
            history.append((t, *rod.position_collection[:2, -1]))
    return np.array(history), rod.position_collection[:2].T.copy(), time.perf_counter() - t0


def _ddbsc_run(n: int, dt: float, damping: float, duration: float, every: float):
    """The same with ddbsc (alpha scheme, Greville disks, rest="initial")."""
    t0 = time.perf_counter()
    c = rod_constants()
    strand = straight_strand(n, PE_ROD["length"], PE_ROD["radius"])
    mat = Material.rod(
        strand, mass=c["rho_a"], stretching=c["ea"], bending=c["ei"], damping=damping * c["rho_a"]
    )
    sim = Simulation(
        strand,
        mat,
        constraints=clamp(),
        forces=[Gravity([0.0, -GRAVITY])],
        scheme="alpha",
        rho_inf=0.9,
        dt=dt,
        rest="initial",
    )
    stride = max(1, round(every / dt))
    history = [(0.0, *strand.skeleton(1.0))]
    state = sim.state
    for state in sim.run(round(duration / dt)):
        if state.step % stride == 0:
            history.append((state.time, *state.curve.skeleton(1.0)))
    shape = state.curve.skeleton(np.linspace(0.0, 1.0, 101))
    return np.array(history), shape, time.perf_counter() - t0


def pyelastica_comparison(
    elements: Sequence[int] = (25, 50, 100),
    disks: int = 16,
    duration: float = 1.0,
    settle: float = 1.5,
    damping: float = 2.0,
    settle_damping: float = 16.0,
    pe_dt: float = 1e-5,
    ddbsc_dt: float = 1e-3,
    every: float = 0.01,
) -> PyElasticaStudy:
    """The rod of :data:`PE_ROD` released from horizontal: ddbsc beside PyElastica.

    Parameters
    ----------
    elements : sequence of int
        PyElastica's element counts (the last, the finest, is the comparison's).
    disks : int
        ddbsc's Greville disks.
    duration, damping : float
        The trajectory run: simulated seconds and the velocity damping rate (1/s).
    settle, settle_damping : float
        The settling run (near-critical damping) for the settled shape.
    pe_dt, ddbsc_dt : float
        Time steps (PyElastica's explicit step is bound by the rod's radius: its shear and
        rotation modes need dt below about 3e-5 s here).

    Returns
    -------
    PyElasticaStudy
        ``version=None`` if PyElastica is not installed.
    """
    try:
        import elastica  # noqa: F401
    except ImportError:
        return PyElasticaStudy(version=None)
    from ddbsc.bench import pyelastica_version

    c = rod_constants()
    ref = elastica_reference(
        c["rho_a"] * GRAVITY * PE_ROD["length"] ** 3 / c["ei"], PE_ROD["length"], distributed=True
    )
    ref_tip = ref.y[2:, -1] * 1.0
    out = PyElasticaStudy(version=pyelastica_version())
    out.settled["elastica"] = ref.y[2:].T.copy()
    runs = []
    label = f"ddbsc {disks} disks"
    hist, _, wall = _ddbsc_run(disks, ddbsc_dt, damping, duration, every)
    _, shape, wall2 = _ddbsc_run(disks, ddbsc_dt, settle_damping, settle, every)
    out.ddbsc_label = label
    runs.append(
        (
            label,
            f"{disks} Greville disks, alpha rho_inf 0.9, dt {fmt(ddbsc_dt)}",
            hist,
            shape,
            wall + wall2,
        )
    )
    out.params["ddbsc"] = (
        f'{disks} cubic Greville disks, `Material.rod`, `rest="initial"`, `FixDisks([0, 1])`, '
        f"`ConstantRadii()`, generalized-alpha (rho_inf 0.9) at dt = {fmt(ddbsc_dt)}"
    )
    for m in elements:
        hist, shape, wall = _pyelastica_run(m, pe_dt, damping, duration, every)
        _, shape, wall2 = _pyelastica_run(m, pe_dt, settle_damping, settle, every)
        runs.append(
            (
                f"PyElastica {m} elements",
                f"{m} elements, dt {fmt(pe_dt)}",
                hist,
                shape,
                wall + wall2,
            )
        )
    finest = runs[-1][2]
    pe_errors = []
    for name, disc, hist, shape, wall in runs:
        k = min(len(hist), len(finest))
        diff = float(np.hypot(*(hist[:k, 1:] - finest[:k, 1:]).T).max()) / PE_ROD["length"]
        err = float(np.hypot(*(shape[-1] - ref_tip))) / PE_ROD["length"]
        out.trajectories[name] = hist
        out.settled[name] = shape
        out.settled_errors[name] = err
        out.rows.append([name, disc, diff if name != runs[-1][0] else None, err, wall])
        if name.startswith("PyElastica"):
            pe_errors.append(err)
    out.trajectory_difference = out.rows[0][2]
    out.settled_difference = float(np.hypot(*(runs[0][3][-1] - runs[-1][3][-1])))
    if len(elements) >= 2:
        out.pe_order = -fit_order(list(elements), pe_errors)
    out.params |= {
        **PE_ROD,
        **c,
        "pe_dt": pe_dt,
        "damping": damping,
        "settle_damping": settle_damping,
        "duration": duration,
        "settle": settle,
    }
    return out
