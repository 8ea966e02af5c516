"""The validation report behind ``ddbsc validate``: run every study, write ``report.md``.

Usage::

    python -m validation.report [-o DIR] [--quick]

or ``ddbsc validate -o DIR``. The report and its PNG plots go to ``DIR`` (default
``results/validation``, which git ignores).

The report opens with a table of the claims it tests: each :class:`Section` declares its
claims (:class:`Claim`: what is claimed, how it is measured from the study's result, and the
bound it must meet), and the verdicts are computed from the results of the run.
"""

from __future__ import annotations

import argparse
import math
import platform
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path

import numpy as np

from .common import TALLY, fit_order, fmt, md_table
from .studies import (
    assembly,
    balance,
    damping,
    gauss,
    inertia,
    modes,
    monitor,
    rest,
    rest_eb,
    rest_elastica,
    rest_pyelastica,
    sag,
    schemes,
    stencil,
    table1,
    tangent,
)

#: Study parameters of the full report and of the quick one (tests, smoke runs).
FULL = {
    "assembly": {},
    "gauss": {},
    "stencil": {},
    "rest": {},
    "inertia": {},
    "balance": {},
    "modes": {},
    "sag": {},
    "damping": {},
    "table1": {},
    "rest_eb": {},
    "rest_elastica": {},
    "rest_pyelastica": {},
    "tangent": {},
    "schemes": {},
    "monitor": {},
}
QUICK = {
    "assembly": {"nus": (21, 41, 81), "degrees": (3,)},
    "gauss": {
        "qs": (2, 3, 4, 5, 6),
        "check_degrees": (3,),
        "check_qs": (2, 4, 7),
    },
    "stencil": {"nus": (21, 41, 81)},
    "rest": {"n_steps": 5},
    "inertia": {"dts": (2e-3, 1e-3), "duration": 0.04, "implicit_dt": 2e-3},
    "balance": {"dts": (2e-3, 1e-3), "duration": 0.04},
    "modes": {"n_disks": (12,), "grids": (None, "fd")},
    "sag": {"nus": (41, 81)},
    "damping": {"dt": 2e-2, "duration": 4.5, "schemes": ("explicit",)},
    "table1": {"n_steps": 60},
    "rest_eb": {"disks": (8, 16), "even_disks": (16,)},
    "rest_elastica": {"disks": (8, 12, 16), "direct_disks": None},
    "rest_pyelastica": {
        "elements": (25, 50),
        "disks": 12,
        "duration": 0.5,
        "settle": 1.0,
        "pe_dt": 2e-5,
    },
    "tangent": {"n_modes": 1, "per_period": 200, "periods": 3},
    "schemes": {
        "curves": ("thin",),
        "schemes": ("alpha, rho_inf = 1", "alpha, rho_inf = 0.8"),
        "energy_curves": ("fat",),
        "transient_rtol": None,
        "transient_check_rtol": None,
        "transient": (
            schemes.LEAST_DISSIPATIVE,
            "alpha, rho_inf = 0.8 (default)",
            "explicit (paper)",
        ),
        "every": 8,
        "strands": (1, 10),
        "repeats": 5,
        "block_s": 0.1,
    },
    "monitor": {"rtol": None, "alpha_t640": False, "every": 8},
}

#: The smallest and the largest sizes of each study of the full report (disk counts, grids,
#: degrees, element counts, curves, time steps), with the sizes its claims name: what the
#: tests run (``tests/validation/test_report_edges.py``), so that no case of the full report
#: falls between the quick report and the full one. Durations and repeats stay short
#: where they are not sizes.
EDGES = {
    "assembly": {"nus": (21, 321), "degrees": (3, 4)},
    "gauss": {"qs": (2, 7), "check_degrees": (2, 5), "check_qs": (2, 7)},
    "stencil": {"nus": (21, 321)},
    "rest": {},
    "inertia": {"dts": (2e-3, 1.25e-4), "duration": 0.04, "implicit_dt": 1e-3},
    "balance": {"dts": (1e-3, 5e-4), "duration": 0.04},
    "modes": {"n_disks": (12, 24)},
    "sag": {"nus": (41, 321)},
    "damping": {"dt": 1e-2, "duration": 4.5},
    "table1": {"n_steps": 60},
    "rest_eb": {"disks": (6, 16, 32), "even_disks": (8, 16, 32)},
    "rest_elastica": {"disks": (6, 16, 48)},
    "rest_pyelastica": {
        "elements": (25, 100),
        "disks": 16,
        "duration": 0.2,
        "settle": 1.0,
        "pe_dt": 2e-5,
    },
    "tangent": {},
    "schemes": {
        "divisions": (160, 640),
        "energy_divisions": (80, 320),
        "rtol": 1e-10,
        "check_rtol": None,
        "transient_rtol": None,
        "transient_check_rtol": None,
        "every": 8,
        "strands": (1, 100),
        "repeats": 1,
        "block_s": 0.05,
    },
    "monitor": {"rtol": None, "every": 8},
}


@dataclass(frozen=True)
class Bound:
    """An interval ``[low, high]`` (either end may be open) that a measured value must lie in."""

    low: float | None = None
    high: float | None = None

    def holds(self, value: float) -> bool:
        return (self.low is None or value >= self.low) and (self.high is None or value <= self.high)

    def text(self) -> str:
        if self.low is not None and self.high is not None:
            return f"{_number(self.low)} to {_number(self.high)}"
        if self.low is not None:
            return f">= {_number(self.low)}"
        return f"<= {_number(self.high)}"


def _number(x: float) -> str:
    """``1e-12``, ``0.005``, ``1.8``: the shortest plain form of a bound."""
    return f"{x:g}".replace("e-0", "e-").replace("e+0", "e")


@dataclass(frozen=True)
class Claim:
    """One claim of a section, checked against a study's result.

    Attributes
    ----------
    text : str
        The claim, as a statement.
    quantity : str
        What is measured, e.g. ``"fitted order"``.
    measure : callable
        ``measure(result) -> float or None``; None when the claim could not be measured in
        this run (e.g. without :mod:`fem_reference`).
    bound : Bound
    timing : bool
        A wall-clock measurement on a shared machine, whose load moves it: its verdict is
        reported, but does not count in :func:`validate`'s failures (a warning instead).
    """

    text: str
    quantity: str
    measure: Callable
    bound: Bound
    timing: bool = False

    def evaluate(self, result) -> tuple[float | None, str]:
        """``(value, verdict)``, the verdict ``"pass"``, ``"FAIL"`` or ``"not run"``."""
        value = self.measure(result)
        if value is None or (isinstance(value, float) and math.isnan(value)):
            return None, "not run"
        value = float(value)
        return value, "pass" if self.bound.holds(value) else "FAIL"


@dataclass(frozen=True)
class Section:
    """One study of the report.

    ``intro`` says what is compared against what; ``claims`` are checked on the study's
    result; ``conclusion`` is what the section establishes when all of them hold.
    """

    key: str
    title: str
    run: Callable
    intro: str
    claims: tuple = ()
    conclusion: str = ""

    @property
    def number(self) -> str:
        return self.title.split(".")[0]


# -- measures of the claims (each reads one study's result) -------------------------------------
def _smallest(values) -> float:
    return float(min(values))


def _last_pair_order(h, errors) -> float:
    """Order between the last two grids of a refinement."""
    return fit_order(h[-2:], errors[-2:])


def _reference_change(a) -> float | None:
    return max(a.reference_self.values()) if a.reference_self else None


def _gauss_reference_change(g) -> float | None:
    values = [r.reference_self for r in g.runs.values() if r.reference_self is not None]
    return max(values) if values else None


def _spread_ratio(i) -> float:
    """Smallest ratio, over the radii, of the paper's to the consistent energy spread at the
    smallest dt."""
    return min(
        i.spread[("paper", radii)][-1] / i.spread[("consistent", radii)][-1]
        for radii in ("constant", "free")
    )


def _balance(b, scheme: str, inertia: str) -> list:
    """Rows of one scheme and inertia form: ``[scheme, inertia, radii, drifts..., order]``."""
    return [r for r in b.rows if r[0] == scheme and r[1] == inertia]


def _balance_ratio(b) -> float:
    paper = {r[2]: r[-2] for r in _balance(b, "explicit", "paper")}
    return min(paper[r[2]] / r[-2] for r in _balance(b, "explicit", "consistent"))


def _stop_time(run) -> float:
    """Time at which a run stopped because a radius reached zero (inf if it did not)."""
    return float(run.t[-1]) if run.failure and "radius" in run.failure else math.inf


def _unchanged_radii(run) -> float:
    """Largest relative radius change of a completed run (inf if it stopped)."""
    return float(run.radius_change.max()) if run.failure is None else math.inf


def _pe(measure):
    """A PyElastica claim's measure: None (not run) when PyElastica is not installed."""
    return lambda r: None if r.version is None else measure(r)


def _pe_share(r) -> float:
    """ddbsc-PyElastica settled difference over PyElastica's own error (finest grid)."""
    finest = [k for k in r.settled_errors if k.startswith("PyElastica")][-1]
    return r.settled_difference / r.settled_errors[finest]


def _implicit_increase(i) -> float:
    return max(r[2] for r in i.implicit if r[0] == "consistent")


SECOND_ORDER = Bound(1.8)
ROUND_OFF = Bound(high=1e-12)


SECTIONS = (
    Section(
        "assembly",
        "1. Finite-difference assembly (the paper's scheme) against the exact-integrand reference",
        assembly.engine_vs_reference,
        "The engine's finite-difference M, D, K, distributed-force vector and potential energy "
        "(section 6.1 of the paper; `grid=(nu, nv)` or `Grid.knot_aligned`) against "
        "`fem_reference`, an independent scikit-fem quadrature of the exact derivatives of J, "
        "over five refinements of the paper's uniform grid and of the knot-aligned grid, with "
        "fitted orders of convergence.",
        (
            Claim(
                "Uniform grid: M, D and f converge at second order",
                "smallest fitted order",
                lambda a: _smallest(a.uniform.orders[k] for k in ("M", "D", "f")),
                SECOND_ORDER,
            ),
            Claim(
                "Knot-aligned grid: M, D and f converge at second order",
                "smallest fitted order",
                lambda a: _smallest(a.aligned.orders[k] for k in ("M", "D", "f")),
                SECOND_ORDER,
            ),
            Claim(
                "Knot-aligned grid: K converges at second order",
                "fitted order",
                lambda a: a.aligned.orders["K"],
                SECOND_ORDER,
            ),
            Claim(
                "Knot-aligned grid: every stiffness term of the cubic converges at second order",
                "smallest fitted order, last 3 grids",
                lambda a: _smallest(a.aligned.term_tail_orders[3].values()),
                SECOND_ORDER,
            ),
            Claim(
                "Uniform grid: the cubic beta11 term converges at first order only",
                "order between the last 2 grids",
                lambda a: _last_pair_order(a.uniform.term_h[3], a.uniform.term_errors[3]["beta11"]),
                Bound(0.8, 1.6),
            ),
            Claim(
                "FD default (`finite_difference_grid`): K within 1 % of the reference",
                "relative K error",
                lambda a: a.fd_default["errors"]["K"],
                Bound(high=1e-2),
            ),
            Claim(
                "The reference is converged",
                "largest change at order + 4, refine + 1",
                _reference_change,
                ROUND_OFF,
            ),
        ),
        "The paper's finite-difference scheme converges to the exact integrals at second order on "
        "the knot-aligned grid; on the paper's own uniform grid K of a cubic curve converges at "
        "first order only.",
    ),
    Section(
        "gauss",
        "2. Gauss assembly (the default grid) against the exact-integrand reference",
        gauss.gauss_rules,
        "The engine's default grid (Gauss points in every knot span, derivatives of J exact; "
        '`docs/math.md`, "Gauss points with exact derivatives") against a fine `fem_reference` '
        "assembly on five curves, beside the FD default of section 1 on the same curves; then "
        "the engine against `fem_reference` at the same Gauss rule, where the two must agree to "
        "round-off.",
        (
            Claim(
                "The engine's Gauss rule equals fem_reference at the same rule",
                "largest relative difference",
                lambda g: g.check_max if g.check else None,
                ROUND_OFF,
            ),
            Claim(
                "Gauss default: K error at least 5 times below the FD default's, on every curve",
                "smallest ratio",
                lambda g: _smallest(r.factor("K") for r in g.runs.values()),
                Bound(5.0),
            ),
            Claim(
                "Gauss default: M, D and f errors at least 50 times below the FD default's",
                "smallest ratio",
                lambda g: _smallest(r.factor(k) for r in g.runs.values() for k in ("M", "D", "f")),
                Bound(50.0),
            ),
            Claim(
                "Gauss default (K to its tolerance 1e-6): at least 2 times fewer points than "
                "the FD default has nodes",
                "smallest ratio",
                lambda g: _smallest(r.fd["points"] / r.default["points"] for r in g.runs.values()),
                Bound(2.0),
            ),
            Claim(
                "Gauss errors fall geometrically in the points per span q",
                "smallest factor per added point (M, K, f)",
                lambda g: _smallest(r.rates[k] for r in g.runs.values() for k in ("M", "K", "f")),
                Bound(2.0),
            ),
            Claim(
                "The fine reference is converged",
                "largest change at order + 4, refine + 1",
                _gauss_reference_change,
                ROUND_OFF,
            ),
        ),
        "The default Gauss rule is computed correctly (an independent implementation of the same "
        "rule agrees to round-off), and on every test curve it is more accurate than the FD "
        "default with at least ten times fewer points.",
    ),
    Section(
        "stencil",
        "3. The printed mixed-derivative stencil of eq. (21) (erratum 1)",
        stencil.misprinted_stencil,
        "K with the mixed-derivative stencil of eq. (21) as printed, and with the central "
        "stencil ddbsc uses, against `fem_reference` over five refinements of the uniform grid "
        '(`docs/math.md`, "Erratum 1").',
        (
            Claim(
                "Printed stencil: the beta12 term diverges under refinement",
                "fitted order",
                lambda s: fit_order(s.h, s.term["paper"]),
                Bound(high=-1.0),
            ),
            Claim(
                "Printed stencil: the whole K diverges under refinement",
                "fitted order",
                lambda s: s.orders["paper"],
                Bound(high=0.0),
            ),
            Claim(
                "Central stencil: the beta12 term converges at second order",
                "fitted order",
                lambda s: fit_order(s.h, s.term["central"]),
                SECOND_ORDER,
            ),
            Claim(
                "The dense central beta12 term equals the engine's",
                "relative difference",
                lambda s: s.engine_check,
                ROUND_OFF,
            ),
        ),
        "The mixed stencil of eq. (21) as printed is inconsistent and makes K diverge; the central"
        " stencil converges.",
    ),
    Section(
        "rest",
        "4. The sign of G^T M q0 in eq. (23) (erratum 2)",
        rest.rest_state_sign,
        "A body put at rest, stepped by every engine scheme and by eq. (23) as printed and with "
        'its sign corrected: does it stay at rest? (`docs/math.md`, "Erratum 2").',
        (
            Claim(
                "Engine: a body at rest stays at rest (both schemes, both inertia forms, with "
                "and without constraints)",
                "largest displacement",
                lambda r: r.engine_max,
                Bound(high=1e-10),
            ),
            Claim(
                "Eq. (23) with + G^T M q0: a body at rest stays at rest",
                "first-step displacement",
                lambda r: r.first_step("eq. (23) literal, corrected"),
                Bound(high=1e-10),
            ),
            Claim(
                "Eq. (23) as printed: a body at rest moves",
                "first-step displacement",
                lambda r: r.first_step("eq. (23) literal, printed"),
                Bound(0.1),
            ),
        ),
        "Eq. (23) needs + G^T M q0: with it, and in every engine run, a body at rest stays at "
        "rest.",
    ),
    Section(
        "inertia",
        "5. The inertia term (erratum 3) and the implicit scheme's dissipation",
        inertia.inertia_energy,
        "Conservation of T + U without damping or force, with the paper's literal inertia term "
        "and with the consistent I p' that ddbsc uses, as dt is refined (explicit scheme), and "
        'whether the implicit scheme dissipates at every step (`docs/math.md`, "Erratum 3").',
        (
            Claim(
                "Explicit scheme, consistent term: the energy error converges at second order",
                "smallest fitted order (constant, free radii)",
                lambda i: _smallest(i.orders[("consistent", r)] for r in ("constant", "free")),
                SECOND_ORDER,
            ),
            Claim(
                "Explicit scheme, the paper's term: the energy error stalls instead",
                "largest fitted order (constant, free radii)",
                lambda i: max(i.orders[("paper", r)] for r in ("constant", "free")),
                Bound(high=1.2),
            ),
            Claim(
                "Explicit scheme, smallest dt: the paper's term's energy error is at least 10 "
                "times the consistent term's",
                "smallest ratio of the spreads",
                _spread_ratio,
                Bound(10.0),
            ),
            Claim(
                "Implicit scheme, consistent term: T + U never rises",
                "largest step increase / E(0)",
                _implicit_increase,
                ROUND_OFF,
            ),
        ),
        "With the paper's inertia term the explicit scheme converges to an equation that does not "
        "conserve energy; with the consistent term it conserves it to second order, and the "
        "implicit scheme dissipates at every step.",
    ),
    Section(
        "balance",
        "6. Energy balance of each integrator",
        balance.energy_balance,
        "The balance T + U + dissipated - work, which the continuous equations keep constant, "
        "for each scheme and inertia form with damping and a load, at two time steps.",
        (
            Claim(
                "Explicit scheme, consistent term: the balance closes at second order",
                "smallest observed order",
                lambda b: _smallest(r[-1] for r in _balance(b, "explicit", "consistent")),
                SECOND_ORDER,
            ),
            Claim(
                "Explicit scheme, consistent term: drift at the finest dt below 5e-3",
                "largest drift",
                lambda b: max(r[-2] for r in _balance(b, "explicit", "consistent")),
                Bound(high=5e-3),
            ),
            Claim(
                "Explicit scheme, the paper's term: drift at least 5 times the consistent one's",
                "smallest ratio",
                _balance_ratio,
                Bound(5.0),
            ),
        ),
        "With the consistent inertia term the explicit scheme keeps the energy balance to second "
        "order in dt; with the paper's term it does not.",
    ),
    Section(
        "modes",
        "7. Vibration frequencies of a string, a beam and both",
        modes.mode_frequencies,
        "The lowest transverse frequencies of a thin straight curve, from the engine's K and M "
        "and from the exact-quadrature ones of `fem_reference`, against the closed form "
        '(`docs/math.md`, "String and beam frequencies").',
        (
            Claim(
                "Default grid: the first three frequencies match the closed form",
                "largest relative error",
                lambda m: m.max_error_default,
                Bound(high=5e-3),
            ),
            Claim(
                "Default grid: the assembly adds nothing measurable to the B-spline "
                "discretisation's error",
                "largest difference from the exact-quadrature frequencies",
                lambda m: m.assembly_errors.get("default"),
                Bound(high=1e-5),
            ),
        ),
        "The engine reproduces the string and beam frequencies to the accuracy of the cubic "
        "B-spline discretisation.",
    ),
    Section(
        "sag",
        "8. Static sag of a string",
        sag.string_sag,
        "The static shape of a thin string under a uniform load against the parabola "
        '(`docs/math.md`, "Sag of a string").',
        (
            Claim(
                "Default grid: the sag is the parabola",
                "relative max error",
                lambda s: s.default_error,
                Bound(high=1e-6),
            ),
            Claim(
                "Uniform FD grid: the sag error converges",
                "fitted order",
                lambda s: s.order,
                Bound(1.5),
            ),
            Claim(
                "The default grid's remaining error is the finite radius's, as r^2",
                "error ratio for a 10 times thinner curve",
                lambda s: s.default_error / s.thin_error,
                Bound(95.0, 105.0),
            ),
        ),
        "The engine reproduces the string's parabola; what remains at the default grid is the "
        "effect of the curve's finite width.",
    ),
    Section(
        "damping",
        "9. Modal damping",
        damping.modal_damping,
        "The damping ratio of the first string mode, measured from a simulated free decay, "
        'against gamma / (2 mu omega_1) (`docs/math.md`, "Modal damping").',
        (
            Claim(
                "Explicit scheme: the measured damping ratio is gamma / (2 mu omega_1)",
                "relative error",
                lambda d: abs(d.zeta("explicit") / d.zeta_exact - 1.0),
                Bound(high=0.02),
            ),
        ),
        "The damping matrix gives the textbook modal damping ratio.",
    ),
    Section(
        "table1",
        "10. Table 1: Experiments 1 and 2",
        table1.table1,
        "The two experiments of the paper's Table 1, free radii and `ConstantRadii`, on a curve "
        'of our own (`docs/math.md`, "Free radii contract" and "Erratum 4").',
        (
            Claim(
                "Experiment 1 (free radii): the radii change by more than 50 %",
                "largest relative change",
                lambda t: t.runs["free"].radius_change.max(),
                Bound(0.5),
            ),
            Claim(
                "Experiment 1: a radius reaches zero and the engine stops the run",
                "time at which the engine stopped it",
                lambda t: _stop_time(t.runs["free"]),
                Bound(high=0.5),
            ),
            Claim(
                "Experiment 2 (ConstantRadii): the run completes with the radii unchanged",
                "largest relative radius change",
                lambda t: _unchanged_radii(t.runs["constant"]),
                ROUND_OFF,
            ),
        ),
        "Under Table 1's load free radii collapse and the engine stops the run when one reaches "
        "zero; with ConstantRadii the same experiment runs to the end.",
    ),
    Section(
        "rest_eb",
        "11. Rest shapes: Euler-Bernoulli, small deflection",
        rest_eb.euler_bernoulli,
        'A straight clamped strand with `rest="initial"` and `Material.rod` densities '
        "(`validation/studies/rest_eb.py`) under a small tip load and its own weight, and "
        "its first three bending frequencies, against Euler-Bernoulli; disks at the Greville "
        "abscissae, and evenly spaced for contrast.",
        (
            Claim(
                "Greville disks: tip deflection within 0.5 % of P L^3 / (3 EI) and q L^4 / (8 EI)",
                "largest relative error, every disk count",
                lambda e: max(
                    e.static_error("greville", r[1]) for r in e.rows if r[0] == "greville"
                ),
                Bound(high=5e-3),
            ),
            Claim(
                "Greville disks, 16: the first three bending frequencies within 1 %",
                "largest relative error",
                lambda e: e.frequency_error("greville", 16),
                Bound(high=1e-2),
            ),
            Claim(
                "Evenly spaced disks, 16: converge slowly (static error above 0.5 %)",
                "largest static relative error",
                lambda e: e.static_error("even", 16),
                Bound(5e-3),
            ),
        ),
        "A rest-shape strand from `Material.rod` is an Euler-Bernoulli cantilever with the EI "
        "and rho A it was given; draw it with Greville disks.",
    ),
    Section(
        "rest_elastica",
        "12. Rest shapes: the elastica, large deflection",
        rest_elastica.elastica,
        "The same cantilever under a dead vertical tip load, P L^2 / EI = 1, 3 and 10 (the tip "
        "turns 82 degrees), solved by `static_solve`, against the elastica solved by "
        "`scipy.integrate.solve_bvp`; the tip error as the disks are refined.",
        (
            Claim(
                "16 Greville disks: tip within 1 % of the length of the elastica's, every load",
                "largest tip error / L",
                lambda r: r.error_at(16),
                Bound(high=1e-2),
            ),
            Claim(
                "The tip error converges in the number of disks faster than second order",
                "steepest fitted slope over the loads (the slowest load)",
                lambda r: max(r.orders.values()),
                Bound(high=-2.0),
            ),
            Claim(
                "static_solve bends the straight rod to every load in at most 30 Newton iterations",
                "most Newton iterations over the loads and disk counts",
                lambda r: max(r.iterations.values()),
                Bound(high=30),
            ),
        ),
        "The rest-shape energy, measured in a frame that turns with the curve, reproduces the "
        "large-deflection elastica.",
    ),
    Section(
        "rest_pyelastica",
        "13. Rest shapes against PyElastica",
        rest_pyelastica.pyelastica_comparison,
        "A thin, nearly inextensible rod clamped at one end, released from horizontal under "
        'gravity: ddbsc (`rest="initial"`, `Material.rod`) beside PyElastica\'s Cosserat rod '
        "(a code nobody here wrote), both beside the gravity elastica for the settled shape.",
        (
            Claim(
                "ddbsc's settled tip within 1e-3 L of the elastica",
                "tip error / L",
                _pe(lambda r: r.settled_errors[r.ddbsc_label]),
                Bound(high=1e-3),
            ),
            Claim(
                "The ddbsc-PyElastica difference is PyElastica's: its settled-tip error "
                "falls at first order in its element length",
                "fitted order",
                _pe(lambda r: r.pe_order),
                Bound(0.8, 1.3),
            ),
            Claim(
                "... and the settled difference is PyElastica's own error against the elastica",
                "difference / PyElastica's error, finest grid",
                _pe(_pe_share),
                Bound(0.8, 1.2),
            ),
        ),
        "ddbsc's rod and PyElastica's agree up to PyElastica's first-order clamp error; "
        "ddbsc is the closer of the two to the elastica.",
    ),
    Section(
        "tangent",
        "14. The exact tangent: modes against the engine's own oscillation, Newton statics",
        tangent.tangent_study,
        "The frequencies of `modes`, which linearises eq. (19) with the exact tangent "
        "d(K(p) p)/dp (`ddbsc.dynamics.analysis`), against the frequency the engine's own "
        "simulation oscillates at when started on the mode with a tiny amplitude, on a thin and "
        "a fat curve; and `static_solve`, Newton's method on the same tangent.",
        (
            Claim(
                "modes gives the frequency the simulation oscillates at, thin and fat",
                "largest relative difference",
                lambda t: t.max_error,
                Bound(high=1e-4),
            ),
            Claim(
                "With K held at the shape (modes with tangent=False) the fat curve's frequencies "
                "are off",
                "largest relative difference, fat",
                lambda t: t.held_error("fat") if "fat" in t.ratios else None,
                Bound(5e-3),
            ),
            Claim(
                "static_solve converges on the fat curve in at most 8 Newton iterations",
                "largest number of iterations",
                lambda t: max(it for k, (it, _) in t.newton.items() if k.startswith("fat")),
                Bound(high=8),
            ),
            Claim(
                "static_solve converges quadratically on the fat curve",
                "smallest observed order",
                lambda t: min(t.convergence_order(k) for k in t.newton if k.startswith("fat")),
                SECOND_ORDER,
            ),
        ),
        "The modes are the linearisation of the engine's own dynamics, and the static solver is "
        "Newton's method, quadratic on the fat curve.",
    ),
    Section(
        "schemes",
        "15. The second-order implicit scheme (generalized-alpha) against a reference",
        schemes.scheme_study,
        '`Simulation(scheme="alpha")` (generalized-alpha, Newton on the exact tangent; '
        "`ddbsc.dynamics.alpha`) beside the paper's implicit and explicit schemes, against a "
        "reference solution of the engine's own ODE by scipy's DOP853 at rtol 1e-12: the fitted "
        "order in dt on smooth releases, energy conservation without dissipation, the error on "
        "a stiff transient and the cost per step on the benchmark strands.",
        (
            Claim(
                "alpha is second order in dt on the first-mode releases (T/160 to T/640; "
                "rho_inf = 1 and 0.8; every curve)",
                "smallest fitted order",
                lambda s: s.smallest_mode_order(),
                SECOND_ORDER,
            ),
            Claim(
                "The paper's implicit scheme is first order",
                "largest fitted order",
                lambda s: (
                    max(s.orders("implicit (paper)").values())
                    if ("thin", "implicit (paper)") in s.errors
                    else None
                ),
                Bound(0.7, 1.3),
            ),
            Claim(
                "The reference is converged far below the errors measured",
                "largest change from rtol 1e-10, / motion",
                lambda s: s.reference_change,
                Bound(high=1e-6),
            ),
            Claim(
                "alpha with rho_inf = 1, no damping: the spread of T + U shrinks at second order",
                "smallest fitted order",
                lambda s: s.smallest_spread_order(),
                SECOND_ORDER,
            ),
            Claim(
                "Stiff transient at the output step T/160, alpha at rho_inf = 1 with adaptive "
                "substeps (tolerance = 1e-5): error at most 3 % of the motion",
                "error / motion (inf: the run failed)",
                lambda s: s.transient_error("alpha, rho_inf = 1, tolerance = 1e-5"),
                Bound(high=0.03),
            ),
            Claim(
                "An alpha step costs at most 3 times the paper's implicit step (benchmark strands)",
                "largest ratio of the fastest blocks",
                lambda s: s.cost_ratio,
                Bound(high=3.0),
                timing=True,
            ),
        ),
        "The generalized-alpha scheme is second order against an independent integration of "
        "the same equations where dt resolves the motion, conserves energy at second order "
        "without dissipation, meets the stiff transient at its output step with adaptive "
        "substeps and costs at most three paper implicit steps.",
    ),
    Section(
        "monitor",
        "16. The run monitor",
        monitor.monitor_study,
        "The monitor of every scheme (`ddbsc.dynamics.monitor`, on by default) on the stiff "
        "transient of section 12: explicit steps beyond the stability limit must be refused, "
        "naming the step, and correct runs let through untouched; and its verdicts over every "
        "run of this report.",
        (
            Claim(
                "Explicit steps at omega_max dt = 2.7 are refused at once, the last good state "
                "kept",
                "step refused",
                lambda m: m.blowup_step(2.7),
                Bound(high=2),
            ),
            Claim(
                "Explicit steps at omega_max dt = 5 are refused at once, the last good state kept",
                "step refused",
                lambda m: m.blowup_step(5.0),
                Bound(high=2),
            ),
            Claim(
                "The fine explicit run of the stiff transient passes untouched",
                "largest difference from the unmonitored run",
                lambda m: m.untouched("explicit, dt = 1/(16 omega_max(0))"),
                Bound(high=0.0),
            ),
            Claim(
                "alpha at rho_inf = 1, T/640, on the stiff transient: the monitor refuses the "
                "step that creates energy in the whip",
                "refused for energy created (1: yes)",
                lambda m: m.refused_for_energy("alpha, rho_inf = 1, T/640"),
                Bound(1.0),
            ),
            Claim(
                "alpha at rho_inf = 0.8 (the remedy the refusal names), T/640: passes untouched",
                "largest difference from the unmonitored run",
                lambda m: m.untouched("alpha, rho_inf = 0.8, T/640"),
                Bound(high=0.0),
            ),
            Claim(
                "Every other run of this report passes the monitor",
                "steps refused outside the deliberate runs",
                lambda m: m.other_refusals,
                Bound(high=0),
            ),
        ),
        "The monitor refuses the explicit blow-ups at their first step and a step that creates "
        "energy, and lets the correct runs, and every other run of the report, through "
        "untouched.",
    ),
)


def run_studies(quick: bool = False, only: tuple[str, ...] | None = None) -> dict:
    """Run the studies; returns ``{key: (result, seconds)}``."""
    params = QUICK if quick else FULL
    out = {}
    TALLY.reset()
    for section in SECTIONS:
        if only is not None and section.key not in only:
            continue
        t0 = time.perf_counter()
        with TALLY.section(section.key):  # the monitor's verdicts (section 13)
            result = section.run(**params[section.key])
        out[section.key] = (result, time.perf_counter() - t0)
    return out


def _git_commit() -> str:
    try:
        return subprocess.run(
            ["git", "rev-parse", "--short", "HEAD"],
            capture_output=True,
            text=True,
            check=True,
            cwd=Path(__file__).resolve().parent,
        ).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def verdicts(results: dict) -> list[tuple]:
    """``(section, number, claim, value, verdict)`` of every claim of the studies that were run.

    ``number`` is ``"<section>.<i>"``, e.g. ``"1.3"``.
    """
    out = []
    for section in SECTIONS:
        if section.key not in results:
            continue
        result = results[section.key][0]
        for i, claim in enumerate(section.claims, start=1):
            value, verdict = claim.evaluate(result)
            out.append((section, f"{section.number}.{i}", claim, value, verdict))
    return out


def summary(results: dict) -> list[str]:
    """The report's summary: one table row per claim, with its measured value and verdict."""
    rows = verdicts(results)
    failed = [r for r in rows if r[4] == "FAIL"]
    skipped = [r for r in rows if r[4] == "not run"]
    head = f"{len(rows)} claims tested: {len(rows) - len(failed) - len(skipped)} pass"
    head += f", {len(failed)} fail" if failed else ""
    slow = [r for r in failed if r[2].timing]
    head += f" ({len(slow)} of them timings, which the machine's load moves)" if slow else ""
    head += (
        f", {len(skipped)} not run (fem_reference or PyElastica missing, or not in a quick run)"
        if skipped
        else ""
    )
    table = md_table(
        ["#", "claim", "measured", "value", "bound", "verdict"],
        [
            [
                number,
                claim.text,
                claim.quantity,
                value,
                claim.bound.text(),
                "**FAIL**" if verdict == "FAIL" else verdict,
            ]
            for _, number, claim, value, verdict in rows
        ],
    )
    return [head + ".", "", table]


def section_verdict(section: Section, result) -> str:
    """The verdict that closes a section: pass with its conclusion, or what failed."""
    if not section.claims:
        return ""
    checked = [(i, c, *c.evaluate(result)) for i, c in enumerate(section.claims, start=1)]
    failed = [(i, c, v) for i, c, v, verdict in checked if verdict == "FAIL"]
    if failed:
        return (
            "**Verdict: FAIL** ("
            + "; ".join(
                f"{section.number}.{i}: {c.quantity} {fmt(v)}, bound {c.bound.text()}"
                for i, c, v in failed
            )
            + ")."
        )
    if all(verdict == "not run" for *_, verdict in checked):
        return "**Verdict: not run.**"
    if len(checked) == 1:
        numbers = f"claim {section.number}.1"
    else:
        numbers = f"claims {section.number}.1-{section.number}.{len(checked)}"
    return f"**Verdict: pass** ({numbers}). {section.conclusion}".rstrip()


def write_report(results: dict, outdir: Path, quick: bool, total: float) -> Path:
    """Render the studies' Markdown and plots into ``outdir/report.md``."""
    outdir = Path(outdir)
    outdir.mkdir(parents=True, exist_ok=True)
    stamp = datetime.now(UTC).strftime("%Y-%m-%d %H:%M UTC")
    lines = [
        "# ddbsc validation report",
        "",
        f"Generated {stamp} from commit {_git_commit()} "
        f"({'quick' if quick else 'full'} run, {total:.1f} s on {platform.machine()}, "
        f"Python {platform.python_version()}, numpy {np.__version__}).",
        "Produced by `ddbsc validate` / `python -m validation.report`; every number below is "
        "computed by the code in `validation/` at the time of the run. The derivations behind "
        "the comparisons, the paper's errata and the analytic benchmarks are in `docs/math.md`. "
        "Unless a section names another grid, the engine runs on its default grid, the Gauss "
        "rule of section 2 (`ddbsc.assembly.default_grid`); 'FD default' is "
        "`ddbsc.assembly.finite_difference_grid`, the paper's finite-difference scheme on a "
        "knot-aligned grid (section 1).",
        "",
        "## Summary",
        "",
        "Each row is a claim that a section tests: the value measured in this run and the "
        "bound it must meet (the bounds are declared with the sections, in "
        "`validation/report.py`).",
        "",
        *summary(results),
        "",
        "| study | run time (s) |",
        "| --- | --- |",
        *[f"| {s.title} | {results[s.key][1]:.1f} |" for s in SECTIONS if s.key in results],
        "",
    ]
    for section in SECTIONS:
        if section.key not in results:
            continue
        result, _ = results[section.key]
        lines += [f"## {section.title}", ""]
        if section.intro:
            lines += [section.intro, ""]
        lines += [result.to_markdown(), ""]
        verdict = section_verdict(section, result)
        if verdict:
            lines += [verdict, ""]
        for path in result.plot(outdir):
            lines += [f"![{path.stem}]({path.name})", ""]
    report = outdir / "report.md"
    tmp = report.with_suffix(".md.tmp")
    tmp.write_text("\n".join(lines), encoding="utf-8")
    tmp.replace(report)
    return report


@dataclass(frozen=True)
class Outcome:
    """What :func:`validate` wrote and which claims failed.

    Attributes
    ----------
    path : Path
        The written ``report.md``.
    failed : tuple of str
        Numbers (``"12.3"``) of the claims that fail in this run; empty when all hold.
    slow : tuple of str
        Numbers of the timing claims (:attr:`Claim.timing`) that fail in this run.
    """

    path: Path
    failed: tuple[str, ...]
    slow: tuple[str, ...] = ()


def validate(outdir: str | Path = "results/validation", quick: bool = False) -> Outcome:
    """Run every validation study, write ``report.md`` and its plots into ``outdir``.

    Parameters
    ----------
    outdir : str or Path
        Output folder (created if missing).
    quick : bool
        Reduced studies (seconds instead of minutes); the numbers are coarser and some
        claims are not measured.

    Returns
    -------
    Outcome
    """
    t0 = time.perf_counter()
    results = run_studies(quick)
    path = write_report(results, Path(outdir), quick, time.perf_counter() - t0)
    rows = [(n, claim) for _, n, claim, _, verdict in verdicts(results) if verdict == "FAIL"]
    failed = tuple(number for number, claim in rows if not claim.timing)
    return Outcome(path, failed, tuple(number for number, claim in rows if claim.timing))


def main(outdir: str | Path = "results/validation", quick: bool = False) -> Path:
    """:func:`validate`, returning the written ``report.md`` only."""
    return validate(outdir, quick).path


def _cli(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m validation.report", description=__doc__)
    parser.add_argument("-o", "--output", default="results/validation", metavar="DIR")
    parser.add_argument("--quick", action="store_true", help="reduced, fast studies")
    args = parser.parse_args(argv)
    outcome = validate(args.output, quick=args.quick)
    print(outcome.path)
    if outcome.slow:
        print(f"timings that fail (machine load?): {', '.join(outcome.slow)}", file=sys.stderr)
    if outcome.failed:
        print(f"claims that fail: {', '.join(outcome.failed)}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(_cli())
