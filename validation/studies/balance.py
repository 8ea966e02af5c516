"""Section "balance": the energy balance T + U + dissipated - work of each scheme and inertia
form, with damping and a load, at two time steps.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ddbsc import Gravity, Material

from ..common import energy_history, fit_order, lines, md_table


# -- energy balance ---------------------------------------------------------------------------
@dataclass
class EnergyBalanceStudy:
    """Drift of ``T + U + dissipated - work`` for each integrator, damped and loaded.

    Attributes
    ----------
    dts : list of float
    duration : float
    rows : list
        ``[scheme, inertia, radii, drift at dts[0], drift at dts[1], observed order]``;
        drift is ``max |B(t) - B(0)|`` over the run relative to the largest energy term.
    histories : dict
        ``(scheme, inertia, radii) -> (t, B(t) - B(0))`` at the finest dt, for the plot.
    """

    dts: list
    duration: float
    rows: list
    histories: dict

    def to_markdown(self) -> str:
        head = ["scheme", "inertia", "radii"] + [f"drift, dt = {dt}" for dt in self.dts]
        return "\n".join(
            [
                "Test curve, mu = 1, gamma = 0.5, alpha = 1, beta = 0.1, gravity-like load "
                f"g = (0, -2), ends fixed, transverse initial velocity, {self.duration} s. "
                "Balance B = T + U + dissipated - work (the engine's State bookkeeping); drift = "
                "max |B(t) - B(0)| / max(E(0), max T, max |work|, max dissipated).",
                "",
                md_table(head + ["observed order"], self.rows),
                "",
                "The implicit scheme is first order and dissipative: its numerical dissipation is "
                "not part of `dissipated`, so its drift is O(dt) by design; the consistent "
                "explicit scheme balances to O(dt^2); with the paper's inertia term the balance "
                "does not converge (section 5).",
            ]
        )

    def plot(self, outdir: Path) -> list[Path]:
        return [
            lines(
                Path(outdir) / "energy_balance.png",
                {f"{s}, {i}, {r}": h for (s, i, r), h in self.histories.items()},
                "t",
                "B(t) - B(0)",
                f"Energy balance at dt = {self.dts[-1]}",
            )
        ]


def energy_balance(dts: Sequence[float] = (1e-3, 5e-4), duration: float = 0.2):
    """Energy balance of each integrator with damping and a force.

    Returns
    -------
    EnergyBalanceStudy
    """
    material = Material(mu=1.0, gamma=0.5, alpha=1.0, beta=0.1)
    forces = [Gravity([0.0, -2.0])]
    rows, histories = [], {}
    for scheme in ("explicit", "implicit"):
        for inertia in ("consistent", "paper"):
            for radii in ("constant", "free"):
                drifts = []
                for dt in dts:
                    h = energy_history(scheme, inertia, radii, dt, duration, material, forces)
                    b = h["T"] + h["U"] + h["dissipated"] - h["work"]
                    scale = max(b[0], h["T"].max(), np.abs(h["work"]).max(), h["dissipated"].max())
                    drifts.append(np.abs(b - b[0]).max() / scale)
                histories[(scheme, inertia, radii)] = (h["t"], b - b[0])
                rows.append([scheme, inertia, radii] + drifts + [fit_order(dts, drifts)])
    return EnergyBalanceStudy(dts=list(dts), duration=duration, rows=rows, histories=histories)
