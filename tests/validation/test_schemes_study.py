"""The validation sections on the exact tangent, the second-order scheme and the monitor in
quick form (report sections 14-16): their verdicts, and the numbers behind them.

The stiff transient misses 3 % of the motion at a fixed step of T/160 with alpha at
rho_inf = 1 (13 % against DOP853): the release starts every mode, the fastest at
omega_max dt = 1.1, and one end later whips through at about 25 times omega_max, which no
fixed step of T/160 resolves. Claim 15.5 is therefore on adaptive substeps at that output
step (``tolerance=1e-5``: about 1 %), which a quick run measures only in
:func:`test_adaptive_substeps_meet_the_transient_target`.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from ddbsc import SimulationError
from validation import common, references, report
from validation.studies import schemes

KEYS = ("tangent", "schemes", "monitor")
#: Claims that fail, with why (none).
KNOWN_MISSES: dict[str, str] = {}
#: Claims a quick run does not measure: the paper's implicit scheme's order, the adaptive
#: transient and alpha at T/640 on the transient.
NOT_RUN_QUICK = {"15.2", "15.5", "16.4", "16.5"}
#: Timings on shared cores: measured, but a loaded machine moves them (the full report's
#: value is the one that counts).
TIMINGS = {"15.6"}


@pytest.fixture(scope="module")
def quick():
    return report.run_studies(quick=True, only=KEYS)


def test_verdicts(quick):
    rows = {number: (claim, value, verdict) for _, number, claim, value, verdict in
            report.verdicts(quick)}  # fmt: skip
    assert len(rows) == sum(len(s.claims) for s in report.SECTIONS if s.key in KEYS)
    for number, (claim, value, verdict) in rows.items():
        if number in KNOWN_MISSES:
            assert verdict == "FAIL", (number, value)
        elif number in NOT_RUN_QUICK:
            assert verdict == "not run", (number, value)
        elif number in TIMINGS:
            assert verdict in ("pass", "FAIL") and 0 < value < np.inf, (number, value)
        else:
            assert verdict == "pass", (number, claim.text, value)


def test_tangent_numbers(quick):
    t = quick["tangent"][0]
    assert t.max_error < 1e-4
    assert t.held_error("fat") > 5e-3  # K held at the shape is measurably wrong when fat
    assert t.ratios["fat"] > 0.4 and t.ratios["thin"] < 0.1
    iterations, history = t.newton["fat, force-free"]
    assert iterations <= 8 and history[-1] < 1e-12


def test_scheme_numbers(quick):
    s = quick["schemes"][0]
    for scheme in ("alpha, rho_inf = 1", "alpha, rho_inf = 0.8"):
        errors = s.errors[("thin", scheme)]
        assert np.all(np.diff(errors) < 0) and errors[0] < 1e-2
    assert s.smallest_alpha_order() >= 1.8
    assert s.smallest_spread_order() >= 1.8
    assert set(s.mode_errors) == {("thin", "alpha, rho_inf = 1"), ("thin", "alpha, rho_inf = 0.8")}
    for errors in s.mode_errors.values():  # the first-mode releases: asymptotic too
        assert common.fit_order(1.0 / np.array(s.divisions), errors) >= 1.8
    assert "**Smooth releases.**" in s.to_markdown()
    tr = s.transient
    # the transient is stiff: omega_max grows (24x at its spike; sampled every 8 steps in
    # quick mode, the samples catch at least 3x of it)
    assert tr["peak"] > 3 * tr["omega_max"]
    rows = {r[0]: r for r in tr["rows"]}
    # past the whip's old Newton failure (step 45): it completes, or the monitor stops it
    # (which depends on the grid and round-off: the whip amplifies differences)
    least = rows[schemes.LEAST_DISSIPATIVE][4]
    assert least is None or ("created energy" in least and "Newton" not in least)
    assert "created energy" in rows["explicit (paper)"][4]  # refused, deliberately
    assert rows["alpha, rho_inf = 0.8 (default)"][4] is None
    assert all(r[3] >= 0 for r in s.cost) and s.cost_ratio > 0


def test_monitor_numbers(quick):
    m = quick["monitor"][0]
    for row in m.blowups:
        assert row[1] == 1 and row[2] and "at step" not in row[3]
        assert "use dt <=" in row[3]
        assert row[4] > 10  # without the monitor: the balance runs away
    assert m.untouched("explicit, dt = 1/(16 omega_max(0))") == 0.0
    assert m.other_refusals == 0 and m.other_checks > 0


def test_sections_render(quick, tmp_path):
    text = report.write_report(quick, tmp_path, quick=True, total=0.0).read_text()
    for section in report.SECTIONS:
        if section.key in KEYS:
            assert section.title in text
    assert "nan" not in text.lower()
    # Only a timing can fail here, and only on a loaded machine.
    failed = {n for _, n, _, _, v in report.verdicts(quick) if v == "FAIL"}
    assert failed <= TIMINGS, failed
    assert text.count("**Verdict: FAIL**") == len(failed)
    assert text.count("**Verdict: pass**") >= 2
    images = [line[line.index("(") + 1 : -1] for line in text.splitlines() if line.startswith("![")]
    assert len(images) == 3 and all((tmp_path / name).is_file() for name in images)


def test_tally_counts_refusals_and_deliberate_runs():
    from ddbsc import Simulation

    tally = common.MonitorTally()
    omega_max = common.transient_setup()[1]
    with tally.section("x"):
        sim = Simulation(common.transient_curve(), common.TRANSIENT_MATERIAL,
                         constraints=references.CONSTRAINTS, scheme="explicit",
                         dt=3.0 / omega_max)  # fmt: skip
        with tally.deliberate(), pytest.raises(SimulationError):
            sim.step()
        with pytest.raises(SimulationError):
            sim.step()
    assert tally.counts["x"] == [2, 1, 1] and tally.refusals[0][0] == "x"
    assert tally.others("y") == (2, 1)


def test_alpha_is_second_order_on_the_quartic_release_on_finer_steps():
    """The quartic release's fitted order over T/160..T/640 falls short (omega_max / omega_1
    = 33: omega_max dt = 1.3 at T/160); on T/640..T/2560 alpha is second order against the
    DOP853 reference."""
    ((ks, errors, ratio),) = schemes.extended_orders(["quartic"], 1e-12).values()
    assert ratio > 20
    h = 1.0 / np.array(ks)
    assert common.fit_order(h, errors) >= 1.9
    assert common.fit_order(h[1:], errors[1:]) >= 1.95


def test_adaptive_substeps_meet_the_transient_target(quick):
    """At a fixed T/160 the transient misses 3 %; with adaptive substeps (the full report's
    tolerance row) the same 80 steps come within 3 % of the fine run, in substeps the
    report counts and states, and claim 15.5 holds."""
    s = quick["schemes"][0]
    label = "alpha, rho_inf = 1, tolerance = 1e-5"
    assert s.transient_error(schemes.LEAST_DISSIPATIVE) > 0.03
    (row,) = schemes.transient_runs(None, None, [label], 8)["rows"]
    assert row[1] < 0.03 and row[4] is None and row[5] > 80
    with_row = dataclasses.replace(s, transient=s.transient | {"rows": [*s.transient["rows"], row]})
    assert f"in {row[5]} substeps" in with_row.to_markdown()
    section = next(sec for sec in report.SECTIONS if sec.key == "schemes")
    claim = section.claims[4]
    assert "adaptive substeps" in claim.text
    assert claim.evaluate(with_row) == (pytest.approx(row[1]), "pass")
