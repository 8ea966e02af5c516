"""Section "monitor": the run monitor on the stiff transient (explicit blow-ups refused,
correct runs untouched), and the monitor's verdicts over every other study of the report
(:data:`validation.common.TALLY`, filled by :func:`validation.report.run_studies`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ddbsc import (
    Simulation,
    SimulationError,
)

from ..common import (
    TALLY,
    TRANSIENT_MATERIAL,
    failure_step,
    fmt,
    md_table,
    motion_error,
    run_positions,
    transient_curve,
    transient_fine_run,
    transient_setup,
    transient_target,
)
from ..references import CONSTRAINTS


@dataclass
class MonitorStudy:
    """The monitor on the stiff transient, and its verdicts over the whole report.

    Attributes
    ----------
    omega_max : float
        The transient's initial omega_max (modes).
    blowups : list
        ``[omega_max dt, refused at step, state kept, message, unmonitored balance / E(0),
        unmonitored max |p - p0| / extent, unmonitored steps]``.
    correct : list
        ``[run, dt, steps, refused, identical to the unmonitored run, error / motion,
        balance]``.
    tally : dict
        ``study -> [checks, refusals, deliberate refusals]`` of this report run (empty when
        the study runs outside the report).
    refusals : list
        ``(study, message)`` of refusals outside deliberate runs.
    """

    omega_max: float
    blowups: list
    correct: list
    tally: dict
    refusals: list
    rtol: float | None = 1e-12

    def blowup_step(self, factor: float) -> float:
        row = next(r for r in self.blowups if r[0] == factor)
        return float(row[1]) if row[2] else float("inf")

    def untouched(self, label: str) -> float:
        """Largest difference from the unmonitored run (inf if refused, nan if not run)."""
        row = next((r for r in self.correct if r[0] == label), None)
        if row is None:
            return float("nan")
        return float("inf") if row[3] else float(row[4])

    def refused_for_energy(self, label: str) -> float:
        """1 if the monitor refused run ``label`` for energy created in a step, else 0 (nan
        if not run)."""
        row = next((r for r in self.correct if r[0] == label), None)
        if row is None:
            return float("nan")
        return float(bool(row[3]) and "energy" in row[3])

    @property
    def other_checks(self) -> int:
        return sum(v[0] for k, v in self.tally.items() if k != "monitor")

    @property
    def other_refusals(self) -> int | None:
        if not self.other_checks:
            return None
        return sum(v[1] for k, v in self.tally.items() if k != "monitor")

    def t640_sentence(self) -> str:
        """What the monitor does with the explicit run at T/640."""
        row = next((r for r in self.correct if r[0] == "explicit, T/640"), None)
        if row is None:
            return ""
        if not row[3]:
            return "The explicit run at T/640 passes the monitor."
        return (
            f"The explicit run at T/640 is refused at {row[3].split(':')[0]}, in the whip of "
            f"the end where omega_max peaks: without the monitor it ends "
            f"{fmt(row[5])} of the motion from the reference with a balance error of "
            f"{fmt(row[6])} E(0) (the fine run: {fmt(self.correct[0][6])}). That is the "
            "monitor's documented per-step tolerance at work (5 % of the energy in play "
            "created in one step; `ddbsc.dynamics.monitor`), not a blow-up: the correct run "
            "is, on this measure, the fine run of the first row."
        )

    def to_markdown(self) -> str:
        blow = [
            [r[0], f"step {r[1]}" if r[1] else "no", r[2], r[3], r[4], r[5], r[6]]
            for r in self.blowups
        ]
        correct = [
            [r[0], r[1], r[2], "refused: " + r[3] if r[3] else "no", r[4], r[5], r[6]]
            for r in self.correct
        ]
        out = [
            "The stiff transient of section 12 (omega_max = "
            f"{fmt(self.omega_max)} at the start), with the monitor at its defaults "
            "(`ddbsc.dynamics.monitor.Monitor`: balance 0.2, per step 0.05, growth 1e4). "
            "**Explicit steps beyond the stability limit**, refused by the monitor; then the "
            "same run with `monitor=False` to T/2 (or until the engine stops it):",
            "",
            md_table(
                [
                    "omega_max dt",
                    "refused",
                    "last good state kept",
                    "message",
                    "unmonitored: balance / E(0)",
                    "max |p - p0| / extent",
                    "steps",
                ],
                blow,
            ),  # fmt: skip
            "",
            "**Correct runs**, with the monitor and without: refused?, the largest difference "
            "between the two runs' positions (0: untouched, bit for bit), the unmonitored "
            "run's error against "
            + (
                "the DOP853 reference of section 12"
                if self.rtol is not None
                else "the fine explicit run (a quick run: no DOP853 reference)"
            )
            + " and its balance max |E + dissipated - work - E(0)| / E(0), over half a "
            "period:",
            "",
            md_table(
                [
                    "run",
                    "dt",
                    "steps",
                    "refused",
                    "max |monitored - unmonitored|",
                    "error / motion",
                    "balance",
                ],
                correct,
            ),  # fmt: skip
            "",
            self.t640_sentence(),
            "",
        ]
        if self.tally:
            rows = [[k, *v] for k, v in self.tally.items()]
            out += [
                "**Every run of this report** is made with the monitor on at its defaults "
                "(no study turns it off, except the unmonitored comparisons above). The "
                "monitor's checks (one per step) and refusals per study in this run; "
                "'deliberate' are the runs made to be refused (the explicit steps beyond the "
                "stability limit here and at T/160 in section 12):",
                "",
                md_table(["study", "steps checked", "refused", "deliberate"], rows),
            ]
            others = [(k, m) for k, m in self.refusals if k != "monitor"]
            if others:
                out += ["", "Refused in the other studies: " + "; ".join(
                    f"{k}: {m}" for k, m in others[:5]) + "."]  # fmt: skip
        else:
            out += ["(The tally of the other studies is made only when the report runs them.)"]
        return "\n".join(out)

    def plot(self, outdir: Path) -> list[Path]:
        return []


def monitor_study(
    factors: Sequence[float] = (2.7, 5.0),
    rtol: float = 1e-12,
    alpha_t640: bool = True,
    every: int = 1,
) -> MonitorStudy:
    """The monitor on the stiff transient; see :class:`MonitorStudy`.

    Returns
    -------
    MonitorStudy
    """
    omega_1, omega_max, period = transient_setup()
    curve, extent = transient_curve(), 3.0

    def simulation(**kw):
        return Simulation(curve, TRANSIENT_MATERIAL, constraints=CONSTRAINTS, **kw)

    blowups = []
    for factor in factors:
        dt = factor / omega_max
        sim = simulation(scheme="explicit", dt=dt)
        before = sim.state
        step, message = 0, "not refused"
        with TALLY.deliberate():
            try:
                sim.step()
            except SimulationError as exc:
                step, message = exc.step, str(exc).split(": ", 1)[-1]
        kept = sim.state is before and np.array_equal(sim.state.p, curve.p)
        free = simulation(scheme="explicit", dt=dt, monitor=False)
        n = int(np.ceil(period / 2 / dt))
        e0, worst, grown, steps = free.state.energy, 0.0, 0.0, 0
        try:
            for s in free.run(n):
                worst = max(worst, abs(s.energy + s.dissipated - s.work - e0) / e0)
                grown = max(grown, float(np.abs(s.p - curve.p).max()) / extent)
                steps = s.step
        except SimulationError as exc:
            steps = f"{steps} (then: {failure_step(str(exc)).split(': ', 1)[-1]})"
        blowups.append([factor, step, kept, message, worst, grown, steps])

    ref = transient_target(rtol, every)
    fine, _, balance, n_half, dt, last = transient_fine_run(every)
    free = simulation(scheme="explicit", dt=dt, monitor=False)
    qs, _, free_worst = run_positions(free, n_half, n_half // 80)
    same = len(qs) == len(fine)
    diff = max(float(np.abs(qs - fine).max()), float(np.abs(free.state.p - last).max()))
    correct = [
        [
            "explicit, dt = 1/(16 omega_max(0))",
            dt,
            n_half,
            "",
            diff if same else float("inf"),
            motion_error(qs, ref),
            free_worst,
        ]
    ]
    cases = []
    cases.append(("explicit, T/640", {"scheme": "explicit"}, period / 640, 320))
    if alpha_t640:
        for rho in (1.0, 0.8):
            cases.append(
                (
                    f"alpha, rho_inf = {rho:g}, T/640",
                    {"scheme": "alpha", "rho_inf": rho},
                    period / 640,
                    320,
                )
            )
    for label, options, h, n in cases:
        stride = n // 80
        watched = simulation(dt=h, **options)
        ps, failure, worst = run_positions(watched, n, stride)
        free = simulation(dt=h, monitor=False, **options)
        qs, free_failure, free_worst = run_positions(free, n, stride)
        if failure:
            diff = float("inf")
            refused = failure_step(failure)
        else:
            diff = float(np.abs(ps - qs).max()) if len(ps) == len(qs) else float("inf")
            refused = ""
        correct.append([label, h, n, refused, diff, motion_error(qs, ref), free_worst])
    tally = {k: list(v) for k, v in TALLY.counts.items()}
    return MonitorStudy(omega_max, blowups, correct, tally, list(TALLY.refusals), rtol)
