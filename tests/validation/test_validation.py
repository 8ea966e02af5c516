"""The validation studies in reduced form: the numbers the report rests on.

The quick studies run once per module (``report.run_studies(quick=True)``, about 15 s);
each test asserts on one study's numbers, and one test renders the report from them.
"""

from __future__ import annotations

import numpy as np
import pytest
import test_schemes_study

from ddbsc import assemble
from ddbsc.assembly import (
    GAUSS_U,
    GAUSS_V,
    Grid,
    default_grid,
    envelope_ratio,
    finite_difference_grid,
)
from validation import report
from validation.common import (
    TERMS,
    bent_curve,
    fat_curve,
    fit_order,
    fmt,
    full_material,
    md_table,
    relative_error,
    term_material,
)
from validation.references import Reference, force_field, sampled_envelope_ratio
from validation.studies import assembly, gauss
from validation.studies.stencil import mixed_derivative

#: Claims of the quick report that fail, and why (see tests/validation/test_schemes_study.py,
#: which also holds the quick run's timing claim loosely).
KNOWN_MISSES = test_schemes_study.KNOWN_MISSES
NOT_RUN_QUICK = test_schemes_study.NOT_RUN_QUICK | test_schemes_study.TIMINGS


@pytest.fixture(scope="module")
def quick():
    return report.run_studies(quick=True)


def result(quick, key):
    return quick[key][0]


# -- helpers -------------------------------------------------------------------------------
def test_fit_order_recovers_a_power_law():
    h = np.array([0.1, 0.05, 0.025])
    assert fit_order(h, 3.0 * h**2) == pytest.approx(2.0)
    assert fit_order(h, 0.5 * h**-1) == pytest.approx(-1.0)


def test_md_table_shape():
    text = md_table(["a", "b"], [[1, 0.5], ["x", 1e-9]])
    lines = text.splitlines()
    assert len(lines) == 4 and all(line.count("|") == 3 for line in lines)


def test_mixed_stencils_on_a_polynomial():
    # f = u^2 v^2: the central stencil is exact for it inside, the printed one is not.
    nu, nv = 11, 9
    u, v = np.linspace(0, 1, nu), np.linspace(-1, 1, nv)
    du, dv = u[1] - u[0], v[1] - v[0]
    uu, vv = np.meshgrid(u, v, indexing="ij")
    f = (uu**2 * vv**2)[:, :, None, None]
    exact = 4.0 * uu * vv
    central = mixed_derivative(f, du, dv, "central")[..., 0, 0]
    paper = mixed_derivative(f, du, dv, "paper")[..., 0, 0]
    np.testing.assert_allclose(central[1:-1, 1:-1], exact[1:-1, 1:-1], atol=1e-12)
    assert np.abs(paper[1:-1, 1:-1] - exact[1:-1, 1:-1]).max() > 1.0


# -- 1. engine against the reference ---------------------------------------------------------
def test_assembly_converges_at_second_order(quick):
    a = result(quick, "assembly")
    u, al = a.uniform, a.aligned
    for lad in (u, al):
        for key in ("M", "D", "f"):
            assert 1.8 < lad.orders[key] < 2.2, (lad.kind, key, lad.orders[key])
            assert np.all(np.diff(lad.errors[key]) < 0), (lad.kind, key)
        assert np.all(np.diff(lad.errors["K"]) < 0), lad.kind
    assert 1.0 < u.orders["K"] < 2.2
    # The knot-aligned grid keeps K (its cubic beta11 term included) second order; the quick
    # ladder has three grids, so "last 3" is all of them.
    assert 1.7 < al.tail_orders["K"] < 2.3, al.tail_orders["K"]
    assert 1.7 < al.term_tail_orders[3]["beta11"] < 2.3, al.term_tail_orders[3]
    assert al.grids == [(24, 6), (42, 11), (84, 21)]  # 7, 13, 27 intervals per span
    fd = a.fd_default
    assert fd["grid"] == (84, 21) and "knot-aligned" in fd["label"]
    assert fd["grid"] == finite_difference_grid(bent_curve(3)).shape
    assert fd["errors"]["M"] < 5e-3 and fd["errors"]["K"] < 1e-2
    if "fem_reference" in a.reference:
        assert max(a.reference_self.values()) < 1e-8


def test_stiffness_terms_converge():
    # Fine grids, one term at a time. On the uniform grid every term but the cubic beta11
    # term is second order; beta11 of a cubic curve is limited to about first order by N'''
    # jumping at the knots. On the knot-aligned grid every term is second order.
    ref = Reference()
    nus = (81, 161, 321)
    for degree in (3, 4):
        curve = bent_curve(degree)
        grids = {k: assembly.study_grids(curve, nus, k) for k in assembly.KINDS}
        for term in TERMS:
            m = term_material(term)
            k_ref = ref.matrices(curve, m)["K"]
            for kind, gs in grids.items():
                h = [assembly.relative_du(curve, g) for g in gs]
                errs = [relative_error(assemble(curve, m, grid=g).K, k_ref) for g in gs]
                order = fit_order(h, errs)
                if degree == 3 and term == "beta11" and kind == "uniform":
                    assert 0.8 < order < 1.6, order
                else:
                    assert 1.7 < order < 2.2, (degree, term, kind, order)


# -- 2. the Gauss rule of the default grid -----------------------------------------------------
def test_gauss_rule_equals_fem_reference_with_the_same_rule(quick):
    g = result(quick, "gauss")
    assert g.check and g.check_max <= 1e-12, g.check


def test_same_rule_check_on_other_degrees_and_the_fat_curve():
    fem = pytest.importorskip("fem_reference")
    m = full_material()
    for curve in (bent_curve(2), bent_curve(5), fat_curve()):
        for q in (3, 5):
            assert gauss.same_rule_difference(curve, m, q, fem) <= 1e-12


def test_gauss_errors_fall_with_the_number_of_points(quick):
    g = result(quick, "gauss")
    for r in g.runs.values():
        for key in ("M", "K", "f"):
            e = np.array(r.errors[key])
            e = e[e > gauss.RATE_FLOOR]
            assert np.all(np.diff(np.log(e)) < 0), (r.name, key, r.errors[key])
            assert r.rates[key] > 2.0, (r.name, key, r.rates[key])
    # Faster than any fixed power: the log-log slope grows from the first pair to the last.
    o = g.runs["bent cubic"].orders["K"]
    assert o[-1] > 1.5 * o[0], o


#: ``default_grid`` of the study's curves, (points per knot span, nv): at least GAUSS_TOTAL = 20
#: points along u, nv = 8 for the fat curve (max abs(r') / abs(c') = 0.876). The margins below
#: are measured at these grids.
DEFAULT_RULES = {  # the default grid's rule at its K tolerance 1e-6 (the heuristic's before)
    "bent cubic": (10, 4),  # 7, 4
    "bent quartic": (12, 4),  # 10, 4
    "fat cubic": (16, 18),  # 7, 8
    "experiment-1 stroke": (4, 4),
    "bench strand": (6, 4),  # 4, 4
}
#: Smallest FD K error / Gauss default K error accepted (measured 126, 1932, 9.8, 1.1e5, 442).
K_MARGINS = {
    "bent cubic": 50,
    "bent quartic": 500,
    "fat cubic": 5,
    "experiment-1 stroke": 1e4,
    "bench strand": 100,
}


def test_gauss_default_against_the_fd_default(quick):
    g = result(quick, "gauss")
    assert set(g.runs) == set(gauss.CURVES) == set(DEFAULT_RULES)
    for name, r in g.runs.items():
        grid = default_grid(gauss.CURVES[name][0]())
        nu, nv = grid.shape
        assert (r.default_q, r.default_nv) == (nu // r.spans, nv) == DEFAULT_RULES[name]
        assert r.default["label"] == f"{nu} x {nv} Gauss"
        assert r.default["points"] == nu * nv < r.fd["points"] / 2
        assert r.default_on_ladder == (r.default_q == r.default_nv), name
        # Better than the FD default on every matrix and the force, by a measured margin.
        assert r.factor("K") > K_MARGINS[name], (name, r.factor("K"))
        for key in ("M", "D", "f"):
            assert r.factor(key) > 50, (name, key, r.factor(key))
    # Where the rule adds points (few spans, fat), 4 x 4 per span was only comparable with the
    # FD default (measured FD K / K 1.26, 0.57, 0.88) and the default is more than 10 times
    # better than it.
    for name, rule in DEFAULT_RULES.items():
        r = g.runs[name]
        e4 = r.errors["K"][r.qs.index(GAUSS_U)]
        if rule == (GAUSS_U, GAUSS_V):
            assert r.default["errors"]["K"] == pytest.approx(e4, rel=1e-12)
        elif name in ("bent cubic", "bent quartic", "fat cubic"):  # the heuristic added them
            assert r.factor_at(GAUSS_U) < 2, (name, r.factor_at(GAUSS_U))
            assert r.default["errors"]["K"] * 10 < e4, name
        else:  # 4 x 4 was far better than FD already: the K tolerance added the points
            assert r.factor_at(GAUSS_U) > 100 and r.default["errors"]["K"] < e4, name
    # The fat curve's default meets the K tolerance against the converged reference (the
    # heuristic's 7 x 8 was u-limited at 3.0e-3); doubling either direction changes little.
    fat = g.runs["fat cubic"]
    e = fat.default["errors"]["K"]
    assert e < 1e-6 and fat.default_doubled["u"] < e and fat.default_doubled["v"] < 1.1 * e
    # The straight, constant-speed stroke: orders of magnitude better than the FD default.
    stroke = g.runs["experiment-1 stroke"]
    for key in ("M", "D", "K", "f"):
        assert stroke.default["errors"][key] * 1000 < stroke.fd["errors"][key], key
    # The texts follow the rule: no "4 x 4 default", the defaults named per curve.
    text = g.to_markdown()
    assert "4 x 4 default" not in text and gauss.rule_text() in text
    assert "**default 10 per span x nv 4**" in text and "**4 (default)**" in text


def test_gauss_study_curves_and_reference():
    # Reference accuracy and the one-direction refinements on the bent curve, directly.
    fem = pytest.importorskip("fem_reference")
    ref = gauss.FineReference()
    assert "fem_reference" in ref.name
    curve, m = bent_curve(3), full_material()
    target = ref.assemble(curve, m)
    assert ref.self_error(curve, m) < 1e-12
    fine = fem.assemble(curve, m, refine=gauss.REFERENCE_REFINE + 1)
    assert relative_error(target["K"], fine.K) < 1e-12
    assert relative_error(target["f"], fem.distributed_force(curve, force_field)) < 1e-12

    def k_error(grid):
        return gauss.engine_errors(curve, m, grid, target)["K"]

    # At 4 x 4 its error is the u-direction's: more points in v alone change nothing.
    e44, e48, e84 = (k_error(Grid.gauss(curve.knots, *qv)) for qv in ((4, 4), (4, 8), (8, 4)))
    assert e48 == pytest.approx(e44, rel=1e-3) and e84 < e44 / 100
    # The heuristic default (3 spans: ceil(20 / 3) = 7 per span, nv 4) is the u-refined rule,
    # and v is converged there too (measured 2.17e-5, 100 times below 4 x 4).
    grid = default_grid(curve, tolerance=None)  # the heuristic rule, before any check
    assert grid.shape == (21, 4)
    e_default = k_error(grid)
    assert e_default == pytest.approx(k_error(Grid.gauss(curve.knots, 7, 4)), rel=1e-12)
    assert k_error(Grid.gauss(curve.knots, 7, 8)) == pytest.approx(e_default, rel=1e-3)
    assert e_default < e44 / 50
    # The fat curve: the study's envelope ratio is fem_reference's, and default_grid's (on the
    # FD nodes) is close enough to pick nv = 8.
    fat = fat_curve()
    assert sampled_envelope_ratio(fat) == pytest.approx(fem.envelope_ratio(fat), rel=1e-6)
    assert envelope_ratio(fat) == pytest.approx(fem.envelope_ratio(fat), rel=1e-3)
    assert default_grid(fat, tolerance=None).shape == (21, 8)  # the heuristic rule


def test_geometric_rate_and_local_orders():
    q = np.arange(2, 8)
    assert gauss.geometric_rate(q, 3.0 * 10.0**-q) == pytest.approx(10.0)
    assert np.allclose(gauss.local_orders(q, 2.0 * q**-3.0), 3.0)
    assert np.isnan(gauss.geometric_rate(q[:2], [1e-3, 1e-4]))


# -- 3. erratum 1 ------------------------------------------------------------------------------
def test_printed_stencil_diverges(quick):
    s = result(quick, "stencil")
    assert s.engine_check < 1e-12
    assert s.full_k["paper"][-1] > s.full_k["paper"][-2]
    assert s.full_k["paper"][-1] > 10 * s.full_k["central"][-1]
    assert s.term["paper"][-1] > 1.0  # the beta12 term alone is off by more than 100 %
    assert np.all(np.diff(s.term["paper"]) > 0)
    assert np.all(np.diff(s.full_k["central"]) < 0)


# -- 4. erratum 2 ------------------------------------------------------------------------------
def test_rest_state_stays_at_rest_only_with_the_derived_sign(quick):
    r = result(quick, "rest")
    assert r.engine_max < 1e-10
    assert r.first_step("eq. (23) literal, corrected") < 1e-10
    assert r.first_step("eq. (23) literal, printed") > 0.1


# -- 5. erratum 3 ------------------------------------------------------------------------------
def test_consistent_inertia_conserves_energy_and_the_paper_term_does_not(quick):
    i = result(quick, "inertia")
    for radii in ("constant", "free"):
        assert 1.7 < i.orders[("consistent", radii)] < 2.3
        assert i.orders[("paper", radii)] < 1.2
        assert i.spread[("paper", radii)][-1] > 10 * i.spread[("consistent", radii)][-1]
    for inertia, radii, increase, loss in i.implicit:
        if inertia == "consistent":
            assert increase <= 1e-12, (radii, increase)
        assert loss > 0


def test_energy_balance(quick):
    b = result(quick, "balance")
    rows = {tuple(r[:3]): r[3:] for r in b.rows}
    for radii in ("constant", "free"):
        drift = rows[("explicit", "consistent", radii)]
        assert drift[-2] < 5e-3 and drift[-1] > 1.7  # small, and second order
        assert rows[("explicit", "paper", radii)][-2] > 5 * drift[-2]
        assert rows[("implicit", "consistent", radii)][-2] > drift[-2]  # O(dt) by design


# -- 6. analytic physics -----------------------------------------------------------------------
def test_frequencies_match_the_closed_form(quick):
    m = result(quick, "modes")
    assert m.max_error_default < 5e-3
    for row in m.rows:
        if row[2] == "fem_reference":
            assert np.abs(np.array(row[6:9], dtype=float)).max() < 2e-3
    if m.assembly_errors:
        # The Gauss default adds (almost) nothing to the B-spline discretisation error; the
        # FD default adds more than it.
        assert m.assembly_errors["default"] < 1e-5
        assert m.assembly_errors["FD default"] > 10 * m.assembly_errors["default"]


def test_string_sag_is_the_parabola(quick):
    s = result(quick, "sag")
    assert s.default_error < 1e-6 and s.fd_error < 1e-2
    assert s.order > 1.5
    # The floor of the Gauss default is the finite radius: r^2.
    assert s.default_error / s.thin_error == pytest.approx(100.0, rel=0.05)
    if s.reference_error is not None:
        assert s.reference_error < 1e-6


def test_modal_damping_ratio(quick):
    d = result(quick, "damping")
    assert d.zeta("explicit") == pytest.approx(d.zeta_exact, rel=0.02)


# -- 7. Table 1 --------------------------------------------------------------------------------
def test_table1_free_radii_collapse_and_constant_radii_sag(quick):
    t = result(quick, "table1")
    free, const = t.runs["free"], t.runs["constant"]
    assert free.failure is not None and "radius" in free.failure
    assert free.t[-1] < 0.5 and free.radius_change.max() > 0.5
    assert np.all(free.radii[-1] > 0)  # the history stops before a radius reaches zero
    assert const.failure is None and len(const.t) == t.n_steps + 1
    assert const.radius_change.max() < 1e-12
    assert const.deflection.min() < 0 and t.static_deflection < 0


# -- the report --------------------------------------------------------------------------------
def test_report_renders(quick, tmp_path):
    path = report.write_report(quick, tmp_path, quick=True, total=0.0)
    text = path.read_text()
    for section in report.SECTIONS:
        assert section.title in text
    images = [line[line.index("(") + 1 : -1] for line in text.splitlines() if line.startswith("![")]
    assert len(images) >= 8
    assert all((tmp_path / name).is_file() for name in images)
    assert "nan" not in text.lower().replace("nanosecond", "")


def test_fine_grid_stand_in_reference():
    # Without fem_reference the study falls back to a fine engine grid and still runs.
    a = assembly.engine_vs_reference(nus=(21, 41), degrees=(), use_fem=False)
    assert "fine grid" in a.reference and not a.reference_self
    assert 1.8 < a.uniform.orders["M"] < 2.2 and 1.8 < a.aligned.orders["M"] < 2.2
    g = gauss.gauss_rules(curves=("bent cubic",), qs=(2, 3, 4), use_fem=False)
    assert "self-convergence" in g.reference and not g.check
    assert np.all(np.diff(g.runs["bent cubic"].errors["K"]) < 0)
    assert "Implementation check not run" in g.to_markdown()


def test_report_claims_hold_and_open_the_report(quick, tmp_path):
    rows = report.verdicts(quick)
    assert len(rows) == sum(len(s.claims) for s in report.SECTIONS) > 20
    assert all(s.claims for s in report.SECTIONS)
    bad = [
        (number, claim.text, value)
        for _, number, claim, value, v in rows
        if v != "pass" and number not in KNOWN_MISSES and number not in NOT_RUN_QUICK
    ]
    assert not bad, bad
    for _, number, _, value, v in rows:  # the known misses still miss (a fix shows here)
        if number in KNOWN_MISSES:
            assert v == "FAIL", (number, value)
    text = report.write_report(quick, tmp_path, quick=True, total=0.0).read_text()
    summary = text[text.index("## Summary") : text.index("## 1. ")]
    for _, number, claim, value, _ in rows:
        assert f"| {number} | {claim.text} | {claim.quantity} | {fmt(value)} |" in summary
    passed = sum(v == "pass" for *_, v in rows)
    failed = {number for _, number, _, _, v in rows if v == "FAIL"}
    head = f"{len(rows)} claims tested: {passed} pass"
    assert head + (f", {len(failed)} fail" if failed else "") in summary
    sections = {number.split(".")[0] for number in failed}
    assert text.count("**Verdict: pass**") == len(report.SECTIONS) - len(sections)
    # The default Gauss rule is spelled out once, in section 2.
    assert text.count(gauss.rule_text()) == 1
    assert "shared/notes" not in text


def test_claim_verdicts_and_a_failing_section():
    claim = report.Claim("x is small", "x", lambda r: r, report.Bound(high=1.0))
    assert claim.evaluate(0.5) == (0.5, "pass")
    assert claim.evaluate(2.0) == (2.0, "FAIL")
    assert claim.evaluate(None) == (None, "not run")
    assert claim.evaluate(float("nan")) == (None, "not run")
    assert report.Bound(0.8, 1.6).text() == "0.8 to 1.6" and report.Bound(1.8).text() == ">= 1.8"
    assert report.Bound(high=1e-12).text() == "<= 1e-12"
    section = report.Section("k", "11. Test", lambda: None, "", (claim,), "It holds.")
    assert report.section_verdict(section, 0.5) == "**Verdict: pass** (claim 11.1). It holds."
    failed = report.section_verdict(section, 2.0)
    assert failed.startswith("**Verdict: FAIL** (11.1: x 2") and "It holds" not in failed
