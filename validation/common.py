"""Shared pieces of the validation studies: test curves, error norms, fits, Markdown, plots."""

from __future__ import annotations

import functools
from collections.abc import Sequence
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import scipy.sparse as sp

from ddbsc import (
    ConstantRadii,
    DiskBSpline,
    FixDisks,
    FixEnds,
    Material,
    Simulation,
    SimulationError,
    modes,
)
from ddbsc.dynamics.monitor import observe

from .references import CONSTRAINTS, greville, reference_solution

#: The 6-disk cubic test curve of the studies: bent skeleton, varying radii.
BENT_DISKS = np.array(
    [
        [0.0, 0.0, 0.30],
        [1.0, 0.6, 0.40],
        [2.0, 0.2, 0.50],
        [3.0, 0.8, 0.45],
        [4.0, 0.3, 0.35],
        [5.0, 0.7, 0.30],
    ]
)


def bent_curve(degree: int = 3) -> DiskBSpline:
    """The 6-disk test curve (:data:`BENT_DISKS`) with clamped uniform knots."""
    return DiskBSpline(BENT_DISKS, degree=degree)


#: A fat variant of :data:`BENT_DISKS`: same skeleton, radii 0.2 to 2.0, so that
#: ``max |r'(u)| / |c'(u)|`` is 0.876: close to losing the envelope (which needs it below 1).
FAT_DISKS = np.column_stack([BENT_DISKS[:, :2], [0.2, 1.1, 2.0, 2.0, 1.1, 0.2]])


def fat_curve(degree: int = 3) -> DiskBSpline:
    """The fat 6-disk test curve (:data:`FAT_DISKS`) with clamped uniform knots."""
    return DiskBSpline(FAT_DISKS, degree=degree)


def full_material() -> Material:
    """A material whose seven densities are all distinct and nonzero."""
    return Material(mu=1.3, gamma=0.7, alpha=(1.0, 0.8), beta=(0.5, 0.3, 0.2))


def straight_curve(n_disks: int = 12, radius: float = 1e-4, degree: int = 3) -> DiskBSpline:
    """A thin straight curve ``c(u) = (u, 0)`` on ``u in [0, 1]``.

    The control points sit at the Greville abscissae of the clamped uniform knot vector,
    which reproduces the linear parametrisation exactly.
    """
    probe = DiskBSpline(
        np.column_stack([np.linspace(0, 1, n_disks), np.zeros(n_disks), np.full(n_disks, radius)]),
        degree=degree,
    )
    t = probe.knots
    greville = np.array([t[i + 1 : i + 1 + degree].mean() for i in range(n_disks)])
    disks = np.column_stack([greville, np.zeros(n_disks), np.full(n_disks, radius)])
    return DiskBSpline(disks, degree=degree, knots=t)


def grid_shape(grid) -> tuple[int, int]:
    """``(nu, nv)`` of an engine grid: a :class:`ddbsc.assembly.Grid` or an ``(nu, nv)`` pair."""
    if hasattr(grid, "shape"):
        return tuple(int(n) for n in grid.shape)
    nu, nv = grid
    return int(nu), int(nv)


def grid_label(grid) -> str:
    """Label of a grid: ``"84 x 21 knot-aligned"``, ``"81 x 21 uniform"`` or ``"20 x 4 Gauss"``.

    A pair ``(nu, nv)`` is uniform.
    """
    nu, nv = grid_shape(grid)
    if getattr(grid, "exact", False):
        return f"{nu} x {nv} Gauss"
    aligned = getattr(grid, "spans", None) is not None
    return f"{nu} x {nv} " + ("knot-aligned" if aligned else "uniform")


def dense(a) -> np.ndarray:
    """A dense ndarray from a sparse matrix or array_like."""
    return a.toarray() if sp.issparse(a) else np.asarray(a, dtype=float)


def relative_error(a, b) -> float:
    """``||a - b||_F / ||b||_F`` (Frobenius for matrices, 2-norm for vectors)."""
    a, b = dense(a), dense(b)
    nb = np.linalg.norm(b)
    return float(np.linalg.norm(a - b) / nb) if nb > 0 else float(np.linalg.norm(a - b))


def fit_order(h: Sequence[float], err: Sequence[float]) -> float:
    """Slope of ``log err`` against ``log h`` (least squares, ``np.polyfit``)."""
    h, err = np.asarray(h, dtype=float), np.asarray(err, dtype=float)
    keep = (err > 0) & np.isfinite(err)
    if keep.sum() < 2:
        return float("nan")
    return float(np.polyfit(np.log(h[keep]), np.log(err[keep]), 1)[0])


def fmt(x, digits: int = 3) -> str:
    """Compact number formatting for tables."""
    if isinstance(x, str):
        return x
    if x is None:
        return "-"
    if isinstance(x, bool | np.bool_):
        return "yes" if x else "no"
    if isinstance(x, int | np.integer):
        return str(int(x))
    x = float(x)
    if not np.isfinite(x):
        return str(x)
    if x == 0:
        return "0"
    if 1e-2 <= abs(x) < 1e4:
        return f"{x:.{digits + 1}g}"
    return f"{x:.{digits - 1}e}"


def md_table(header: Sequence[str], rows: Sequence[Sequence]) -> str:
    """A GitHub-flavoured Markdown table."""

    def cell(x) -> str:
        return fmt(x).replace("|", "\\|")

    lines = ["| " + " | ".join(cell(h) for h in header) + " |", "|" + " --- |" * len(header)]
    for row in rows:
        lines.append("| " + " | ".join(cell(x) for x in row) + " |")
    return "\n".join(lines)


def _figure():
    """A new figure and axes of the report's size, on the Agg backend."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt.subplots(figsize=(6.0, 4.2))


def _labels(ax, xlabel: str, ylabel: str, title: str, which: str = "major") -> None:
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title, fontsize=10)
    ax.grid(True, which=which, alpha=0.3)


def _save(fig, ax, path: Path) -> Path:
    """Legend, layout, write the PNG and close the figure."""
    import matplotlib.pyplot as plt

    ax.legend(fontsize=8)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def loglog(
    path: Path,
    series: dict[str, tuple[Sequence[float], Sequence[float]]],
    xlabel: str,
    ylabel: str,
    title: str,
    slopes: Sequence[float] = (),
) -> Path:
    """Write a log-log plot of ``{label: (x, y)}`` with optional reference slopes."""
    from matplotlib.ticker import NullFormatter

    fig, ax = _figure()
    xs_all = []
    for label, (x, y) in series.items():
        x, y = np.asarray(x, float), np.asarray(y, float)
        ok = (y > 0) & np.isfinite(y)
        ax.loglog(x[ok], y[ok], "o-", label=label)
        xs_all.append(x)
    if slopes and xs_all:
        x = np.concatenate(xs_all)
        x0, x1 = x.min(), x.max()
        ys = [np.asarray(y, float) for _, y in series.values()]
        y_low = 0.5 * min(y[(y > 0) & np.isfinite(y)].min() for y in ys)
        for s in slopes:
            xx = np.array([x0, x1])
            anchor = x0 if s > 0 else x1  # the line starts at the lowest data point
            ax.loglog(xx, y_low * (xx / anchor) ** s, "k:", lw=0.8)
            ax.annotate(f"slope {s:g}", (xx[1], y_low * (xx[1] / anchor) ** s), fontsize=8)
    _labels(ax, xlabel, ylabel, title, which="both")
    if xs_all:  # label the measured abscissae: minor labels of a short decade overlap
        ticks = np.unique(np.concatenate(xs_all))
        ax.set_xticks(ticks, [f"{t:.3g}" for t in ticks], fontsize=8)
        ax.xaxis.set_minor_formatter(NullFormatter())
    return _save(fig, ax, path)


def lines(
    path: Path,
    series: dict[str, tuple[Sequence[float], Sequence[float]]],
    xlabel: str,
    ylabel: str,
    title: str,
    logy: bool = False,
) -> Path:
    """Write a line plot of ``{label: (x, y)}``."""
    fig, ax = _figure()
    for label, (x, y) in series.items():
        ax.plot(x, y, "-", label=label)
    if logy:
        ax.set_yscale("log")
    _labels(ax, xlabel, ylabel, title)
    return _save(fig, ax, path)


def semilogy(
    path: Path,
    series: dict[str, tuple[Sequence[float], Sequence[float]]],
    xlabel: str,
    ylabel: str,
    title: str,
    levels: dict[str, float] | None = None,
    mark_x: float | None = None,
) -> Path:
    """Write a plot of ``{label: (x, y)}`` with a log y axis (markers at the data).

    ``levels`` draws horizontal grey lines, labelled in the legend (``{label: y}``);
    ``mark_x`` a dotted vertical line (e.g. the default of the parameter on the x axis).
    """
    fig, ax = _figure()
    xs_all = []
    for label, (x, y) in series.items():
        x, y = np.asarray(x, float), np.asarray(y, float)
        ok = (y > 0) & np.isfinite(y)
        ax.semilogy(x[ok], y[ok], "o-", label=label)
        xs_all.append(x)
    styles = ("--", ":", "-.")
    for i, (label, y) in enumerate((levels or {}).items()):
        if y > 0 and np.isfinite(y):
            ax.axhline(y, ls=styles[i % len(styles)], lw=1.2, color="0.3", label=label)
    if mark_x is not None:
        ax.axvline(mark_x, ls=":", lw=1.0, color="k")
    _labels(ax, xlabel, ylabel, title, which="both")
    if xs_all:
        ticks = np.unique(np.concatenate(xs_all))
        ax.set_xticks(ticks, [f"{t:g}" for t in ticks])
    return _save(fig, ax, path)


#: u-nodes of the refinement ladder; ``nv = (nu - 1) // 4 + 1`` so both spacings halve.
NU_LADDER = (21, 41, 81, 161, 321)


TERMS = ("alpha11", "alpha22", "beta11", "beta12", "beta22")


def ladder(nus: Sequence[int]) -> list[tuple[int, int]]:
    """Grids ``(nu, nv)`` with ``nv - 1 = (nu - 1) / 4`` (at least 5 nodes)."""
    return [(int(nu), max(5, (int(nu) - 1) // 4 + 1)) for nu in nus]


def term_material(name: str) -> Material:
    """A material with the single stiffness density ``name`` equal to 1."""
    alpha = tuple(1.0 if name == n else 0.0 for n in TERMS[:2])
    beta = tuple(1.0 if name == n else 0.0 for n in TERMS[2:])
    return Material(mu=0.0, alpha=alpha, beta=beta)


def n_spans(curve: DiskBSpline) -> int:
    """Number of nonempty knot spans of ``curve``."""
    return int(np.unique(curve.knots).size - 1)


def transverse_constraints(n_disks: int) -> list:
    """Pinned ends, constant radii and every x held: the transverse problem alone.

    On a thin straight curve the x and y motions decouple and have the same frequencies
    (every frequency appears twice); holding x removes the longitudinal copies without
    changing the transverse ones.
    """
    return [FixEnds(), ConstantRadii(), FixDisks(list(range(n_disks)), coords="x")]


#: Material of the energy studies: the test curve vibrates, nothing is stiff.
ENERGY_MATERIAL = Material(mu=1.0, gamma=0.0, alpha=1.0, beta=0.1)


def initial_velocity(n_disks: int) -> np.ndarray:
    """Transverse initial velocity ``y_i' = sin(i)`` of the energy studies, shape (3N,)."""
    v = np.zeros(3 * n_disks)
    v[1::3] = np.sin(np.arange(n_disks))
    return v


def radii_constraints(radii: str) -> list:
    """``FixEnds()`` plus ``ConstantRadii()`` for ``radii == "constant"``."""
    if radii not in ("constant", "free"):
        raise ValueError(f"radii must be 'constant' or 'free', got {radii!r}")
    return [FixEnds()] + ([ConstantRadii()] if radii == "constant" else [])


# -- erratum 3: the inertia term -------------------------------------------------------------
def energy_history(
    scheme: str,
    inertia: str,
    radii: str,
    dt: float,
    duration: float,
    material: Material = ENERGY_MATERIAL,
    forces: Sequence = (),
) -> dict:
    """Run the test curve from the initial velocity and record the energy bookkeeping.

    Returns
    -------
    dict
        ``"t", "T", "U", "dissipated", "work"`` arrays (including the initial state), and
        ``"failure"`` (the error message, or None).
    """
    curve = bent_curve()
    sim = Simulation(
        curve,
        material,
        constraints=radii_constraints(radii),
        forces=forces,
        scheme=scheme,
        dt=dt,
        inertia=inertia,
        velocity=initial_velocity(curve.n_disks),
    )
    states = [sim.state]
    failure = None
    try:
        for s in sim.run(round(duration / dt)):
            states.append(s)
    except SimulationError as exc:
        failure = str(exc)
    return {
        "t": np.array([s.time for s in states]),
        "T": np.array([s.kinetic for s in states]),
        "U": np.array([s.potential for s in states]),
        "dissipated": np.array([s.dissipated for s in states]),
        "work": np.array([s.work for s in states]),
        "failure": failure,
    }


def straight_strand(
    n: int, length: float = 1.0, radius: float = 0.005, spacing: str = "greville"
) -> DiskBSpline:
    """A straight cubic strand along +x from the origin, ``n`` disks of one radius.

    Parameters
    ----------
    spacing : {"greville", "even"}
        Disks at the Greville abscissae (uniform parameterisation) or evenly spaced
        (the parameter speed drops near the ends).
    """
    if spacing not in ("greville", "even"):
        raise ValueError(f"spacing must be 'greville' or 'even', got {spacing!r}")
    u = greville(n) if spacing == "greville" else np.linspace(0.0, 1.0, n)
    return DiskBSpline(np.c_[length * u, np.zeros(n), np.full(n, radius)])


def clamp() -> list:
    """Root clamped (position and direction: disks 0 and 1) and constant radii."""
    return [FixDisks([0, 1]), ConstantRadii()]


#: Material of the stiff transient (as ``tests/dynamics/test_monitor.py``).
TRANSIENT_MATERIAL = Material(mu=1.0, gamma=0.0, alpha=1.0, beta=0.01)


#: A fat cubic (max |r'|/|c'| about 0.6): fixed ends, constant radii.
RELEASE_FAT_DISKS = [[0, 0, 0.3], [1, 0.3, 0.6], [2, -0.2, 1.0], [3, 0.3, 0.6], [4, 0.0, 0.3]]


def release_fat_curve(radius_scale: float = 1.0) -> DiskBSpline:
    """The fat cubic, radii scaled by ``radius_scale`` (0.15: a thin one)."""
    disks = np.array(RELEASE_FAT_DISKS, dtype=float)
    disks[:, 2] *= radius_scale
    return DiskBSpline(disks)


def release_curves() -> dict[str, DiskBSpline]:
    """The thin, fat and quartic curves of the order study (and of the alpha tests)."""
    x6, x7 = np.linspace(0, 3, 6), np.linspace(0, 3, 7)
    return {
        "thin": DiskBSpline(np.c_[x6, 0.05 * np.sin(x6), np.full(6, 0.05)]),
        "fat": release_fat_curve(),
        "quartic": DiskBSpline(np.c_[x7, 0.1 * np.sin(x7), 0.08 + 0.02 * np.cos(x7)], 4),
    }


def transient_curve() -> DiskBSpline:
    """The stiff transient: 10 cubic disks on [0, 3], y = 0.5 sin(pi x / 3), r = 0.05."""
    x = np.linspace(0.0, 3.0, 10)
    return DiskBSpline(np.c_[x, 0.5 * np.sin(np.pi * x / 3.0), np.full(10, 0.05)])


@functools.cache
def transient_setup():
    """``(omega_1, omega_max, T)`` of the stiff transient's initial shape (modes)."""
    m = modes(transient_curve(), TRANSIENT_MATERIAL, constraints=CONSTRAINTS)
    omega = m.frequencies
    return float(omega[0]), float(omega[-1]), 2 * np.pi / float(omega[0])


@functools.cache
def transient_reference(rtol: float) -> np.ndarray:
    """The stiff transient's reference over half a period, sampled at dt = T / 160."""
    period = transient_setup()[2]
    times = np.linspace(0.0, period / 2, 81)
    return reference_solution(transient_curve(), TRANSIENT_MATERIAL, times, rtol)


def run_positions(sim: Simulation, n_steps: int, every: int = 1):
    """``(positions, failure, balance)``: the initial state and every ``every``-th state of
    ``n_steps`` steps (positions, shape (k, 3N)), the error message of a failed step or None,
    and the largest ``|E + dissipated - work - E(0)| / E(0)`` over the run."""
    ps, e0, worst = [sim.state.p], sim.state.energy, 0.0
    failure = None
    try:
        for s in sim.run(n_steps):
            worst = max(worst, abs(s.energy + s.dissipated - s.work - e0) / e0)
            if s.step % every == 0:
                ps.append(s.p)
    except SimulationError as exc:
        failure = str(exc)
    return np.array(ps), failure, worst


def motion_error(ps: np.ndarray, ref: np.ndarray) -> float:
    """``max |p - p_ref| / max |p_ref - p_ref(0)|`` over the samples both have (inf if the
    run stopped before the end)."""
    if len(ps) < len(ref):
        return float("inf")
    motion = np.abs(ref - ref[0]).max()
    return float(np.abs(ps - ref).max() / motion)


def failure_step(message: str | None) -> str:
    """``"step 45 (t = 0.537): Newton's method ..."`` from a SimulationError message."""
    if not message:
        return "-"
    text = message.replace("simulation failed at ", "")
    head, _, rest = text.partition(": ")
    return f"{head}: {rest.split(';')[0]}"


@functools.cache
def transient_fine_run(every: int = 2):
    """The stiff transient by the explicit scheme at dt = 1/(16 omega_max(0)), to T/2:
    ``(positions at the T/160 samples, omega_max trace (t, w), balance, steps, dt)``.

    omega_max is that of K (what bounds the explicit step), every ``every`` steps."""
    omega_1, omega_max, period = transient_setup()
    n_half = 80 * int(np.ceil(period / 160 * omega_max * 16))  # a multiple of the samples
    dt = period / 2 / n_half
    sim = Simulation(
        transient_curve(), TRANSIENT_MATERIAL, constraints=CONSTRAINTS, scheme="explicit", dt=dt
    )
    stride = n_half // 80
    ps, e0, worst = [sim.state.p], sim.state.energy, 0.0
    ts, ws = [], []
    for s in sim.run(n_half):
        worst = max(worst, abs(s.energy + s.dissipated - s.work - e0) / e0)
        if s.step % stride == 0:
            ps.append(s.p)
        if s.step % every == 0:
            m = modes(s.curve, TRANSIENT_MATERIAL, constraints=CONSTRAINTS, tangent=False)
            ts.append(s.time)
            ws.append(float(m.frequencies[-1]))
    return np.array(ps), (np.array(ts), np.array(ws)), worst, n_half, dt, sim.state.p.copy()


def transient_target(rtol: float | None, every: int) -> np.ndarray:
    """What the transient's runs are measured against: the DOP853 reference at ``rtol``, or
    for ``rtol=None`` (quick runs) the fine explicit run."""
    if rtol is None:
        return transient_fine_run(every)[0]
    return transient_reference(rtol)


# -- 3. the monitor -----------------------------------------------------------------------------
class MonitorTally:
    """The monitor's verdicts over the report: every check of every run, per study.

    :meth:`section` counts, while a study runs, the checks the monitor makes (one per step,
    observed with :func:`ddbsc.dynamics.monitor.observe`) and the steps it refuses; refusals
    inside :meth:`deliberate` (runs made to be refused) are counted apart.
    """

    def __init__(self):
        self.reset()

    def reset(self) -> None:
        """Forget every count (a new report run)."""
        self.counts: dict[str, list] = {}
        self.refusals: list[tuple[str, str]] = []
        self._key = None
        self._deliberate = False

    def _count(self, state, problem: str | None) -> None:
        counts = self.counts.setdefault(self._key, [0, 0, 0])
        counts[0] += 1
        if problem is not None:
            counts[2 if self._deliberate else 1] += 1
            if not self._deliberate:
                self.refusals.append((self._key, problem))

    @contextmanager
    def section(self, key: str):
        """Count the monitor's checks of every run inside the block as study ``key``'s."""
        self._key = key
        self.counts.setdefault(key, [0, 0, 0])
        try:
            with observe(self._count):
                yield
        finally:
            self._key = None

    @contextmanager
    def deliberate(self, flag: bool = True):
        old, self._deliberate = self._deliberate, bool(flag) or self._deliberate
        try:
            yield
        finally:
            self._deliberate = old

    def others(self, key: str) -> tuple[int, int]:
        """``(checks, refusals)`` of the studies other than ``key``."""
        rows = [v for k, v in self.counts.items() if k != key]
        return sum(r[0] for r in rows), sum(r[1] for r in rows)


#: The tally :func:`validation.report.run_studies` fills.
TALLY = MonitorTally()
