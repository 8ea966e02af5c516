"""Section "tangent": the frequencies of :func:`ddbsc.modes` (linearised with the exact tangent)
against the frequency the engine's own simulation oscillates at, started on a mode with a tiny
amplitude (:func:`validation.references.simulated_frequency`); Newton's iterations in
:func:`ddbsc.static_solve`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ddbsc import (
    DiskBSpline,
    Gravity,
    Material,
    modes,
    static_solve,
)

from ..common import fmt, md_table, release_fat_curve, semilogy
from ..references import CONSTRAINTS, simulated_frequency

#: Material of the tangent study (as ``tests/assembly/test_tangent.py``).
TANGENT_MATERIAL = Material(mu=1.0, alpha=1.0, beta=(0.3, 0.2, 0.1))


def max_slope_ratio(curve: DiskBSpline, samples: int = 4001) -> float:
    """``max |r'(u)| / |c'(u)|`` over ``samples`` points of the domain."""
    u = np.linspace(*curve.domain, samples)
    dc, dr = curve.skeleton(u, 1), curve.radius(u, 1)
    return float(np.max(np.abs(dr) / np.hypot(dc[:, 0], dc[:, 1])))


def _or_dash(x: float):
    """``x``, or "-" where it is not a number (too few values above round-off to fit)."""
    return "-" if isinstance(x, float) and np.isnan(x) else x


@dataclass
class TangentStudy:
    """Frequencies of ``modes`` against the simulation's; Newton in ``static_solve``.

    Attributes
    ----------
    rows : list
        ``[curve, mode, omega (tangent), omega (K held), omega simulated, |tangent - sim| /
        sim, |K held - sim| / sim]``.
    ratios : dict
        ``max |r'|/|c'|`` of each curve at its equilibrium.
    per_period, periods : int
        Steps per period and periods of the simulations.
    newton : dict
        ``label -> (iterations, relative residual history)`` of static_solve runs.
    """

    rows: list
    ratios: dict
    per_period: int
    periods: int
    newton: dict

    @property
    def max_error(self) -> float:
        return max(r[5] for r in self.rows)

    def held_error(self, curve: str) -> float:
        return max(r[6] for r in self.rows if r[0] == curve)

    def convergence_order(self, label: str) -> float:
        """Smallest ``log(e_{k+1}/e_k) / log(e_k/e_{k-1})`` over the residuals above 1e-13
        (2 for quadratic convergence)."""
        h = [e for e in self.newton[label][1] if e > 1e-13]
        orders = [np.log(h[k + 1] / h[k]) / np.log(h[k] / h[k - 1]) for k in range(1, len(h) - 1)]
        return float(min(orders)) if orders else float("nan")

    def to_markdown(self) -> str:
        ratio = ", ".join(f"{k} {fmt(v)}" for k, v in self.ratios.items())
        newton_rows = [
            [label, it, " ".join(f"{e:.1e}" for e in h), _or_dash(self.convergence_order(label))]
            for label, (it, h) in self.newton.items()
        ]
        return "\n".join(
            [
                "A fat cubic (5 disks, radii 0.3 to 1.0) and a thin copy (radii "
                "times 0.15), ends fixed, radii constant, mu = 1, alpha = 1, beta = (0.3, 0.2, "
                f"0.1), each at its force-free equilibrium (static_solve); max |r'|/|c'| there: "
                f"{ratio}. `modes` linearises with the exact tangent d(K(p) p)/dp; 'K held' is "
                "`modes(..., tangent=False)`, the engine's modes before the tangent. The "
                "simulated frequency: the explicit scheme started at rest on the mode shape "
                f"with amplitude 1e-6, dt = T/{self.per_period} of that mode, {self.periods} "
                "periods, a line through the zero crossings of the modal coordinate "
                "phi^T M (p - p0) (the scheme's own frequency error at this dt is "
                f"(omega dt)^2/24 = {fmt((2 * np.pi / self.per_period) ** 2 / 24)}).",
                "",
                md_table(
                    [
                        "curve",
                        "mode",
                        "omega, modes",
                        "omega, K held",
                        "omega, simulated",
                        "modes vs simulated",
                        "K held vs simulated",
                    ],
                    self.rows,
                ),
                "",
                "Newton's method in static_solve from the drawn shapes (ends fixed, radii "
                "constant): iterations and the relative residual |G^T (K(p) p - f)| after each; "
                "'order' is the smallest log(e_k+1/e_k)/log(e_k/e_k-1) over the residuals "
                "above round-off (2: quadratic).",
                "",
                md_table(["solve", "iterations", "residual per iteration", "order"], newton_rows),
            ]
        )

    def plot(self, outdir: Path) -> list[Path]:
        series = {
            label: (np.arange(1, len(h) + 1), np.array(h)) for label, (_, h) in self.newton.items()
        }
        return [
            semilogy(
                Path(outdir) / "tangent_newton.png",
                series,
                "Newton iteration",
                "relative residual",
                "static_solve: Newton on the exact tangent",
            )
        ]


def tangent_study(
    curves: Sequence[str] = ("thin", "fat"),
    n_modes: int = 3,
    per_period: int = 400,
    periods: int = 5,
) -> TangentStudy:
    """Frequencies of ``modes`` against the simulated ones; static_solve's iterations.

    Returns
    -------
    TangentStudy
    """
    scales = {"thin": 0.15, "fat": 1.0}
    material = TANGENT_MATERIAL
    rows, ratios, newton = [], {}, {}
    for name in curves:
        drawn = release_fat_curve(scales[name])
        eq = static_solve(drawn, material, constraints=CONSTRAINTS)
        newton[f"{name}, force-free"] = (eq.iterations, eq.history)
        loaded = static_solve(drawn, material, constraints=CONSTRAINTS, forces=[Gravity([0, -0.5])])
        newton[f"{name}, gravity (0, -0.5)"] = (loaded.iterations, loaded.history)
        curve = eq.curve
        ratios[name] = max_slope_ratio(curve)
        m = modes(curve, material, constraints=CONSTRAINTS, count=n_modes)
        held = modes(curve, material, constraints=CONSTRAINTS, count=n_modes, tangent=False)
        for k in range(n_modes):
            omega = float(m.frequencies[k])
            sim = simulated_frequency(curve, material, m.shapes[:, k], omega, per_period, periods)
            old = float(held.frequencies[k])
            rows.append(
                [name, k + 1, omega, old, sim, abs(omega - sim) / sim, abs(old - sim) / sim]
            )
    return TangentStudy(rows, ratios, int(per_period), int(periods), newton)
