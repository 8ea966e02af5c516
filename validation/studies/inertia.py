"""Section "inertia": the inertia term (``docs/math.md``, "Erratum 3") and the implicit scheme's
dissipation: T + U without damping or load as dt is refined, with the paper's term and the
consistent one.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..common import energy_history, fit_order, loglog, md_table


@dataclass
class InertiaStudy:
    """Spread of ``T + U`` (gamma = 0, no force, explicit scheme) against dt.

    Attributes
    ----------
    dts : list of float
    duration : float
    spread : dict of (inertia, radii) to list of float
        ``(max - min) / E(0)`` of ``T + U`` over the run, one per dt.
    orders : dict of (inertia, radii) to float
    implicit : list of (inertia, radii, largest relative step increase, relative loss)
        The implicit scheme at ``implicit_dt`` over the same duration.
    implicit_dt : float
    """

    dts: list
    duration: float
    spread: dict
    orders: dict
    implicit: list
    implicit_dt: float

    def to_markdown(self) -> str:
        keys = list(self.spread)
        head = ["dt"] + [f"{i}, {r} radii" for i, r in keys]
        rows = [[dt] + [self.spread[k][j] for k in keys] for j, dt in enumerate(self.dts)]
        rows.append(["fitted order"] + [self.orders[k] for k in keys])
        rows.append(
            ["fitted order (last 3)"]
            + [fit_order(self.dts[-3:], self.spread[k][-3:]) for k in keys]
        )
        return "\n".join(
            [
                "Test curve (6 cubic disks), mu = 1, alpha = 1, beta = 0.1, gamma = 0, no force, "
                "ends fixed, transverse initial velocity; explicit scheme (24)/(25). Relative "
                f"spread (max - min) / E(0) of T + U over {self.duration} s. `paper` is the "
                "literal - int mu J^T s(t - dt) term, `consistent` the engine's default I p'.",
                "",
                md_table(head, rows),
                "",
                "The literal term stands for only half of I p' in the explicit scheme, so the "
                "scheme converges to another equation, which does not conserve T + U: its "
                "spread stalls at a nonzero limit as dt -> 0 (its fitted order is the slope of "
                "a curve flattening out), while with the consistent term it falls at second "
                "order.",
                "",
                f"Implicit scheme (22)/(23), same runs at dt = {self.implicit_dt}: the largest "
                "increase of T + U from one step to the next (relative to E(0); <= 0 means "
                "monotone dissipation) and the total relative loss.",
                "",
                md_table(
                    ["inertia", "radii", "largest step increase", "relative loss"], self.implicit
                ),
                "",
                self.monotone_sentence(),
            ]
        )

    def monotone_sentence(self) -> str:
        """Which implicit runs dissipated monotonically."""
        mono = [f"{i}/{r}" for i, r, inc, _ in self.implicit if inc <= 0]
        not_mono = [f"{i}/{r}" for i, r, inc, _ in self.implicit if inc > 0]
        out = "Monotone dissipation: " + (", ".join(mono) or "none") + "."
        if not_mono:
            out += (
                " Not monotone (T + U rose in some step): " + ", ".join(not_mono) + ". The "
                "consistent scheme is dissipative by construction; the literal term is not a "
                "consistent force, so nothing guarantees it."
            )
        return out

    def plot(self, outdir: Path) -> list[Path]:
        return [
            loglog(
                Path(outdir) / "inertia_energy.png",
                {f"{i}, {r} radii": (self.dts, s) for (i, r), s in self.spread.items()},
                "dt",
                "spread of T + U / E(0)",
                "Explicit scheme, gamma = 0: energy error against dt",
                slopes=(2,),
            )
        ]


def inertia_energy(
    dts: Sequence[float] = (2e-3, 1e-3, 5e-4, 2.5e-4, 1.25e-4),
    duration: float = 0.15,
    implicit_dt: float = 1e-3,
) -> InertiaStudy:
    """Energy conservation of the explicit scheme with the paper's and the consistent inertia.

    Returns
    -------
    InertiaStudy
    """
    spread, orders, implicit = {}, {}, []
    for inertia in ("paper", "consistent"):
        for radii in ("constant", "free"):
            vals = []
            for dt in dts:
                h = energy_history("explicit", inertia, radii, dt, duration)
                e = h["T"] + h["U"]
                vals.append(np.ptp(e) / e[0] if h["failure"] is None else np.nan)
            spread[(inertia, radii)] = vals
            orders[(inertia, radii)] = fit_order(dts, vals)
            h = energy_history("implicit", inertia, radii, implicit_dt, duration)
            e = h["T"] + h["U"]
            implicit.append([inertia, radii, np.diff(e).max() / e[0], (e[0] - e[-1]) / e[0]])
    return InertiaStudy(
        dts=list(dts),
        duration=duration,
        spread=spread,
        orders=orders,
        implicit=implicit,
        implicit_dt=implicit_dt,
    )
