"""Section "rest_eb": a straight clamped strand with ``rest="initial"`` and
:meth:`ddbsc.Material.rod` densities (a rod of given ``rho A``, ``EA`` and ``EI``) against
Euler-Bernoulli: small tip load and own weight against ``P L^3 / (3 EI)`` and
``q L^4 / (8 EI)``, the first three bending frequencies (picked by mode shape: axial modes lie
between them) against ``(1.8751, 4.6941, 7.8548)^2 sqrt(EI / (rho A L^4))``; Greville disks
and, for contrast, evenly spaced ones.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ddbsc import (
    Gravity,
    Material,
    PointForce,
    modes,
    static_solve,
)

from ..common import (
    clamp,
    fit_order,
    fmt,
    loglog,
    md_table,
    straight_strand,
)
from ..references import BETA_L


# -- 1. Euler-Bernoulli ------------------------------------------------------------------------
@dataclass
class EulerBernoulliStudy:
    """Small deflections and frequencies of a clamped rod against Euler-Bernoulli.

    Attributes
    ----------
    rows : list
        ``[spacing, disks, tip-load error, own-weight error, freq. error 1..3, mode indices]``
        (relative errors, signed).
    length, ei, ea, rho_a, radius, load : float
        The rod; ``load`` is ``P L^2 / EI`` of the tip load and ``q L^3 / EI`` of the weight.
    """

    rows: list
    length: float
    ei: float
    ea: float
    rho_a: float
    radius: float
    load: float

    def _select(self, spacing: str) -> list:
        return [r for r in self.rows if r[0] == spacing]

    def static_error(self, spacing: str = "greville", disks: int | None = None) -> float:
        """Largest |relative error| of tip deflection (tip load, own weight) at ``disks``
        (default: the fewest of the refinement)."""
        rows = self._select(spacing)
        row = rows[0] if disks is None else next(r for r in rows if r[1] == disks)
        return float(max(abs(row[2]), abs(row[3])))

    def frequency_error(self, spacing: str = "greville", disks: int | None = None) -> float:
        """Largest |relative error| of the three bending frequencies at ``disks`` (default:
        the most disks of the refinement)."""
        rows = self._select(spacing)
        row = rows[-1] if disks is None else next(r for r in rows if r[1] == disks)
        return float(np.abs(row[4:7]).max())

    def to_markdown(self) -> str:
        head = ["disks", "spacing", "tip load", "own weight", "omega_1", "omega_2", "omega_3"]
        head.append("bending modes among the lowest")
        rows = [[r[1], r[0], *r[2:7], ", ".join(str(i + 1) for i in r[7])] for r in self.rows]
        even = self._select("even")
        gre = self._select("greville")
        lines = [
            f"Straight cubic strand, length {fmt(self.length)}, radius {fmt(self.radius)}, "
            f"`Material.rod(mass={fmt(self.rho_a)}, stretching={fmt(self.ea)}, "
            f'bending={fmt(self.ei)})`, `rest="initial"`, clamped (`FixDisks([0, 1])`, '
            "`ConstantRadii()`). Signed relative errors of the tip deflection under a tip "
            f"load P (P L^2 / EI = {fmt(self.load)}) against P L^3 / (3 EI) and under its own "
            f"weight q (q L^3 / EI = {fmt(self.load)}, `Gravity`) against q L^4 / (8 EI) "
            "(`static_solve`), and of the first three bending frequencies (`modes`) against "
            "(1.8751, 4.6941, 7.8548)^2 sqrt(EI / (rho A L^4)). Bending modes are picked by "
            "their shape (more transverse than axial motion); with this EA the first axial "
            "mode lies between the second and third bending ones (the last column lists "
            "which of the lowest modes are bending).",
            "",
            md_table(head, rows),
            "",
        ]
        shared = sorted({r[1] for r in gre} & {r[1] for r in even})
        if shared:  # the comparison at the fewest disks both spacings ran
            n = shared[0]
            lines += [
                "With disks at the Greville abscissae the parameterisation is uniform and the "
                "static deflections are those of Euler-Bernoulli to round-off (a cubic "
                "B-spline holds the tip-load solution exactly, and the Galerkin solution of the "
                "weight is exact at the tip); the frequencies converge to a floor of about "
                f"{fmt(abs(gre[-1][4]))} (mode 1) to {fmt(abs(gre[-1][6]))} (mode 3): the "
                "size of the rotary inertia of the width (the region's mass sits at v r off the "
                "skeleton, a radius of gyration r / sqrt(3), which Euler-Bernoulli leaves out) "
                "and of the constants' five digits. **Evenly spaced disks converge "
                f"slowly**: at {n} disks the static error is {fmt(self.static_error('even', n))} "
                f"and the frequency error {fmt(self.frequency_error('even', n))}, against "
                f"{fmt(self.static_error('greville', n))} and "
                f"{fmt(self.frequency_error('greville', n))} with Greville disks"
                + (
                    f"; the even rows' fitted order is {fmt(self.even_order())}"
                    if np.isfinite(self.even_order())
                    else ""
                )
                + ": the parameter speed drops near the ends, and the rest shape's densities "
                "follow it, but the basis resolves the rod poorly there. Draw straight rods with "
                "Greville disks.",
            ]
        return "\n".join(lines)

    def even_order(self) -> float:
        """Fitted order of the even rows' static error against 1 / disks."""
        even = self._select("even")
        if len(even) < 3:
            return float("nan")
        return fit_order([1.0 / r[1] for r in even], [max(abs(r[2]), abs(r[3])) for r in even])

    def plot(self, outdir: Path) -> list[Path]:
        series = {}
        for spacing in ("greville", "even"):
            rows = self._select(spacing)
            if rows:
                n = [r[1] for r in rows]
                series[f"{spacing}: static deflection"] = (
                    n,
                    [max(abs(r[2]), abs(r[3])) for r in rows],
                )
                series[f"{spacing}: frequencies 1-3"] = (n, [np.abs(r[4:7]).max() for r in rows])
        return [
            loglog(
                Path(outdir) / "rest_euler_bernoulli.png",
                series,
                "disks",
                "largest |relative error|",
                "Clamped rod against Euler-Bernoulli: Greville and even disks",
            )
        ]


def _bending_modes(m, n: int, count: int = 3) -> np.ndarray:
    """Indices of the first ``count`` modes whose y motion exceeds their x motion."""
    shapes = m.shapes.reshape(n, 3, -1)
    transverse = (shapes[:, 1] ** 2).sum(axis=0)
    axial = (shapes[:, 0] ** 2).sum(axis=0)
    return np.flatnonzero(transverse > axial)[:count]


def euler_bernoulli(
    disks: Sequence[int] = (6, 8, 12, 16, 24, 32),
    even_disks: Sequence[int] = (8, 16, 32),
    length: float = 1.0,
    ei: float = 2.0,
    ea: float = 1e3,
    rho_a: float = 0.5,
    radius: float = 0.005,
    load: float = 1e-5,
) -> EulerBernoulliStudy:
    """Tip load, own weight and frequencies of a clamped rod (Greville and even disks).

    Parameters
    ----------
    disks, even_disks : sequence of int
        Disk counts of the Greville rows and of the evenly spaced rows.
    load : float
        ``P L^2 / EI`` of the tip load and ``q L^3 / EI`` of the weight (small: linear).

    Returns
    -------
    EulerBernoulliStudy
    """
    p = load * ei / length**2
    q = load * ei / length**3
    exact = BETA_L**2 * np.sqrt(ei / (rho_a * length**4))
    rows = []
    for spacing, counts in (("greville", disks), ("even", even_disks)):
        for n in counts:
            strand = straight_strand(n, length, radius, spacing)
            mat = Material.rod(strand, mass=rho_a, stretching=ea, bending=ei)
            tip = static_solve(
                strand,
                mat,
                constraints=clamp(),
                forces=[PointForce(1.0, 0.0, [0, -p])],
                rest="initial",
            ).curve.skeleton(1.0)
            sag = static_solve(
                strand,
                mat,
                constraints=clamp(),
                forces=[Gravity([0, -q / rho_a])],
                rest="initial",
            ).curve.skeleton(1.0)
            m = modes(strand, mat, constraints=clamp(), rest="initial")
            bend = _bending_modes(m, n)
            freq = np.full(3, np.nan)
            freq[: bend.size] = m.frequencies[bend]
            rows.append(
                [
                    spacing,
                    n,
                    -tip[1] / (p * length**3 / (3 * ei)) - 1.0,
                    -sag[1] / (q * length**4 / (8 * ei)) - 1.0,
                    *(freq / exact - 1.0),
                    [int(i) for i in bend],
                ]
            )
    return EulerBernoulliStudy(rows, length, ei, ea, rho_a, radius, load)
