"""Section "damping": the damping ratio of the first string mode, measured from a simulated free
decay, against ``gamma / (2 mu omega_1)`` (``docs/math.md``, "Modal damping").
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ddbsc import (
    ConstantRadii,
    FixEnds,
    Material,
    Simulation,
    modes,
)
from ddbsc.assembly import default_grid

from ..common import (
    fmt,
    grid_label,
    lines,
    md_table,
    straight_curve,
    transverse_constraints,
)
from ..references import exact_frequencies


# -- modal damping ---------------------------------------------------------------------------
@dataclass
class DampingStudy:
    """Damping ratio of the first string mode measured from a simulated free decay.

    Attributes
    ----------
    gamma, mu, omega_exact : float
    zeta_exact : float
        ``gamma / (2 mu omega_1)`` with the closed-form ``omega_1``.
    rows : list
        ``[scheme, dt, measured omega_d, measured decay rate, measured zeta, rel. error]``.
    histories : dict
        ``scheme -> (t, y(0.5, t))``.
    grid : str
        Label of the engine's grid (the default, :func:`ddbsc.assembly.default_grid`).
    """

    gamma: float
    mu: float
    omega_exact: float
    zeta_exact: float
    rows: list
    histories: dict
    grid: str = ""

    def zeta(self, scheme: str) -> float:
        """Measured damping ratio of ``scheme``."""
        return next(r[4] for r in self.rows if r[0] == scheme)

    def to_markdown(self) -> str:
        return "\n".join(
            [
                f"String (mu = {self.mu}, alpha = 1, gamma = {self.gamma}), 12 thin cubic disks, "
                f"pinned ends, ConstantRadii, default grid ({self.grid}), released from rest in "
                "its first mode shape (amplitude 0.01). The decay rate and damped frequency "
                "come from the peaks of y(0.5, t) (parabolic interpolation, log-linear fit); "
                "zeta = sigma / sqrt(omega_d^2 + sigma^2). Expected "
                f"zeta_1 = gamma / (2 mu omega_1) = {fmt(self.zeta_exact)} (omega_1 = pi).",
                "",
                md_table(
                    ["scheme", "dt", "omega_d", "sigma", "zeta", "rel. error of zeta"], self.rows
                ),
                "",
                "The explicit (central-difference) scheme adds no numerical damping; the implicit "
                "first-order scheme does, which shows up as extra damping.",
            ]
        )

    def plot(self, outdir: Path) -> list[Path]:
        return [
            lines(
                Path(outdir) / "modal_damping.png",
                {s: h for s, h in self.histories.items()},
                "t",
                "y(0.5, t)",
                "Free decay of the first string mode",
            )
        ]


def _peaks(t: np.ndarray, y: np.ndarray):
    """Interpolated local maxima ``(t_k, y_k)`` of a sampled signal."""
    i = np.flatnonzero((y[1:-1] > y[:-2]) & (y[1:-1] >= y[2:])) + 1
    a, b, c = y[i - 1], y[i], y[i + 1]
    off = 0.5 * (a - c) / (a - 2.0 * b + c)
    dt = t[1] - t[0]
    return t[i] + off * dt, b - 0.25 * (a - c) * off


def modal_damping(
    gamma: float = 0.2,
    dt: float = 1e-2,
    duration: float = 6.5,
    schemes: Sequence[str] = ("explicit", "implicit"),
) -> DampingStudy:
    """Measure the first mode's damping ratio from a free decay.

    Returns
    -------
    DampingStudy
    """
    n = 12
    curve = straight_curve(n)
    material = Material(mu=1.0, alpha=1.0, gamma=gamma)
    shape = modes(curve, material, constraints=transverse_constraints(n), count=1).shapes[:, 0]
    shape = shape / shape[1::3][np.argmax(np.abs(shape[1::3]))]  # +1 at the largest y
    start = curve.with_p(curve.p + 0.01 * shape)
    first, ders = curve.basis(np.array(0.5), 0)
    idx = 3 * (int(first) + np.arange(curve.degree + 1)) + 1
    weights = ders[0]
    omega = float(exact_frequencies(material, 1)[0])
    zeta_exact = gamma / (2.0 * material.mu * omega)
    rows, histories = [], {}
    for scheme in schemes:
        sim = Simulation(
            start, material, constraints=[FixEnds(), ConstantRadii()], scheme=scheme, dt=dt
        )
        ts, ys = [0.0], [float(weights @ start.p[idx])]
        for s in sim.run(round(duration / dt)):
            ts.append(s.time)
            ys.append(float(weights @ s.p[idx]))
        t, y = np.array(ts), np.array(ys)
        tp, yp = _peaks(t, y)
        sigma = -np.polyfit(tp, np.log(yp), 1)[0]
        omega_d = 2.0 * np.pi / np.mean(np.diff(tp))
        zeta = sigma / np.hypot(omega_d, sigma)
        rows.append([scheme, dt, omega_d, sigma, zeta, zeta / zeta_exact - 1.0])
        histories[scheme] = (t, y)
    return DampingStudy(
        gamma=gamma,
        mu=1.0,
        omega_exact=omega,
        zeta_exact=zeta_exact,
        rows=rows,
        histories=histories,
        grid=grid_label(default_grid(curve)),
    )
