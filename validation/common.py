"""Shared pieces of the validation studies: test curves, error norms, fits, Markdown, plots."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
import scipy.sparse as sp

from ddbsc import DiskBSpline, Material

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


def fem_reference_module(use_fem: bool = True):
    """:mod:`fem_reference` if wanted and importable (it needs the ``fem`` extra), else None."""
    if not use_fem:
        return None
    try:
        import fem_reference
    except ImportError:  # pragma: no cover - depends on the checkout
        return None
    return fem_reference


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
