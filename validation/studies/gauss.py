"""Section "gauss": the Gauss assembly, the engine's default grid
(``ddbsc.assembly.default_grid``).

``Grid.gauss(knots, q, nv)`` puts ``q`` Gauss-Legendre points in every knot span along u and
``nv`` across ``v in [-1, 1]``, and takes the derivatives of J exactly (second-order jets; see
``docs/math.md``, "Gauss points with exact derivatives"). ``default_grid(curve)`` chooses ``q``
and ``nv`` per curve (:func:`rule_text` says how, from the engine's constants); the study reads
the default's ``q`` and ``nv`` back from the grid of each curve. Two questions:

- accuracy: the errors of M, D, K and of a distributed force against the fine
  :mod:`fem_reference` assembly, for ``q = nv = 2 .. 7`` and with one direction held at
  ``GAUSS_U`` (``GAUSS_V``), the rule's minimum, and at the curve's ``default_grid`` (its own
  row when it is not on the ``q = nv`` ladder), beside the finite-difference default
  (:func:`ddbsc.assembly.finite_difference_grid`, the paper's scheme) on the same curve, and
  the measured rate at which the errors fall;
- implementation: the engine at ``Grid.gauss(knots, q, q)`` against
  ``fem_reference.assemble(..., order=2q - 1, refine=0, v_elements=1)``, which is the same
  tensor Gauss rule computed by independent code (sympy-derived derivatives of J, scikit-fem
  quadrature); the two must agree to round-off.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ddbsc import DiskBSpline, Material, assemble
from ddbsc.assembly import (
    GAUSS_MAX_U,
    GAUSS_PER_RADIAN,
    GAUSS_TOTAL,
    GAUSS_U,
    GAUSS_V,
    GAUSS_V_STEPS,
    Grid,
    default_grid,
    finite_difference_grid,
)

from ..common import (
    bent_curve,
    dense,
    fat_curve,
    fmt,
    full_material,
    grid_label,
    md_table,
    n_spans,
    relative_error,
    semilogy,
)
from ..references import fem_reference_module, force_field, sampled_envelope_ratio

#: Gauss points per knot span (and across v) of the study.
QS = (2, 3, 4, 5, 6, 7)


#: ``refine`` of the fine reference (``fem_reference.assemble(..., refine=4, v_elements=None)``,
#: Gauss order 16, v-elements graded towards the envelope).
REFERENCE_REFINE = 4


#: Errors below this are not used in the fitted rates (the reference's own accuracy is checked
#: separately and is about 1e-15; this leaves a margin).
RATE_FLOOR = 1e-13


#: Matrices and vector compared.
KEYS = ("M", "D", "K", "f")


def experiment1_curve() -> DiskBSpline:
    """The stroke of the ``experiment-1`` scene (8 cubic disks, straight, radii 30-51)."""
    from ddbsc.scenes.loader import load_scene

    return load_scene("experiment-1").runs[0].bodies[0].curve


def bench_strand() -> DiskBSpline:
    """One strand of ``ddbsc bench strands`` (8 cubic disks, length 1, radius 0.01)."""
    from ddbsc.bench import strands_simulation

    return strands_simulation(1).state.curve


#: The curves of the study: key -> (builder, description). The first three are the validation
#: curves (the assembly study's bent curve in both of its degrees, and a fat one close to
#: losing the envelope); the last two are the curves the engine's docstrings quote.
CURVES = {
    "bent cubic": (lambda: bent_curve(3), "the assembly study's 6-disk bent curve, degree 3"),
    "bent quartic": (lambda: bent_curve(4), "the same disks, degree 4"),
    "fat cubic": (
        fat_curve,
        "the bent skeleton with radii 0.2-2.0 (`common.FAT_DISKS`), close to losing the envelope",
    ),
    "experiment-1 stroke": (experiment1_curve, "the curve of the `experiment-1` scene"),
    "bench strand": (bench_strand, "one strand of `ddbsc bench strands`"),
}


#: Curve degrees of the implementation check (bent disks), plus the fat cubic.
CHECK_DEGREES = (2, 3, 4, 5)


def rule_text() -> str:
    """The rule of :func:`ddbsc.assembly.default_grid` in words, from its constants."""
    steps = [
        f"{n} below {bound:g}" if np.isfinite(bound) else f"{n} above" for bound, n in GAUSS_V_STEPS
    ]
    return (
        f"max({GAUSS_U}, ceil({GAUSS_TOTAL} / spans), min({GAUSS_MAX_U}, ceil({GAUSS_PER_RADIAN} "
        "turn))) Gauss-Legendre points per knot span along "
        f"u (`GAUSS_U`, `GAUSS_TOTAL`: at least {GAUSS_TOTAL} along the curve; "
        "`GAUSS_PER_RADIAN`, `GAUSS_MAX_U`: more where the tangent turns fast, `turn` = "
        "`ddbsc.assembly.span_turning`, the largest angle it turns within a span), and nv points "
        "across v by the curve's largest abs(r') / abs(c') (`ddbsc.assembly.envelope_ratio`): "
        + _and(steps)
        + " (`GAUSS_V_STEPS`)"
    )


def _limit(r) -> str:
    """Which direction limits the default grid of a :class:`CurveRun`, from its doublings."""
    e, du, dv = r.default["errors"]["K"], r.default_doubled["u"], r.default_doubled["v"]
    numbers = f"(twice the points per span: K {fmt(du)}, twice nv: {fmt(dv)}, against {fmt(e)})"
    if du < e / 2 and dv > e / 2:
        return "u limits " + numbers
    if dv < e / 2 and du > e / 2:
        return "v limits " + numbers
    return "neither doubling alone settles it " + numbers


def _and(items) -> str:
    """``"a, b and c"``."""
    items = list(items)
    return items[0] if len(items) == 1 else ", ".join(items[:-1]) + " and " + items[-1]


class FineReference:
    """:mod:`fem_reference` at ``refine = REFERENCE_REFINE`` (or, without it, a fine engine rule).

    Attributes
    ----------
    exact : bool
        True when :mod:`fem_reference` is importable.
    name : str
    """

    def __init__(self, use_fem: bool = True):
        self.fem = fem_reference_module(use_fem)
        self.exact = self.fem is not None
        if self.exact:
            self.name = (
                f"`fem_reference.assemble(curve, material, refine={REFERENCE_REFINE}, "
                "v_elements=None)` (scikit-fem Gauss order "
                f"{self.fem.DEFAULT_ORDER}, every span split in {2**REFERENCE_REFINE}, v-elements "
                "graded towards v = +-1 from the envelope ratio; exact derivatives of J)"
            )
        else:
            self.name = (
                "the engine's own Grid.gauss(knots, 24, 24) (fem_reference not used or not "
                "importable: this is a self-convergence check, not an independent reference)"
            )

    def assemble(self, curve: DiskBSpline, material: Material) -> dict:
        """``{"M", "D", "K", "f"}`` of the reference (``f``: :func:`force_field`)."""
        if self.exact:
            a = self.fem.assemble(curve, material, refine=REFERENCE_REFINE)
            f = self.fem.distributed_force(curve, force_field, refine=REFERENCE_REFINE)
            return {"M": a.M, "D": a.D, "K": a.K, "f": f}
        a = assemble(curve, material, grid=Grid.gauss(curve.knots, 24, 24))
        return {"M": a.M, "D": a.D, "K": a.K, "f": a.distributed_force(force_field)}

    def self_error(self, curve: DiskBSpline, material: Material) -> float | None:
        """Largest change of M, D, K when the reference goes to order + 4 and refine + 1."""
        if not self.exact:
            return None
        return max(self.fem.convergence(curve, material, refine=REFERENCE_REFINE).values())


def engine_errors(curve: DiskBSpline, material: Material, grid, target: dict) -> dict:
    """Relative errors (Frobenius; 2-norm for ``f``) of the engine at ``grid``."""
    a = assemble(curve, material, grid=grid)
    out = {k: relative_error(getattr(a, k), target[k]) for k in ("M", "D", "K")}
    out["f"] = relative_error(a.distributed_force(force_field), target["f"])
    return out


def best_time(curve: DiskBSpline, material: Material, grid, repeats: int = 5) -> float:
    """Best of ``repeats`` wall times (s) of one ``assemble`` (machine-dependent)."""
    best = np.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        assemble(curve, material, grid=grid)
        best = min(best, time.perf_counter() - t0)
    return float(best)


def geometric_rate(qs: Sequence[int], errors: Sequence[float], floor: float = RATE_FLOOR):
    """Fit ``log err = a - q log rho``: returns ``rho``, the factor the error falls by per point.

    Only errors above ``floor`` are used; nan with fewer than three of them.
    """
    q, e = np.asarray(qs, float), np.asarray(errors, float)
    keep = (e > floor) & np.isfinite(e)
    if keep.sum() < 3:
        return float("nan")
    return float(np.exp(-np.polyfit(q[keep], np.log(e[keep]), 1)[0]))


def local_orders(qs: Sequence[int], errors: Sequence[float], floor: float = RATE_FLOOR):
    """Log-log slopes between successive q, ``log(e_q / e_q+1) / log((q + 1) / q)``.

    For an error ``C q^-p`` they are all ``p``; if they keep growing, the errors fall faster
    than any power of q. Pairs with an error below ``floor`` are nan.
    """
    q, e = np.asarray(qs, float), np.asarray(errors, float)
    out = np.log(e[:-1] / e[1:]) / np.log(q[1:] / q[:-1])
    out[(e[:-1] <= floor) | (e[1:] <= floor)] = np.nan
    return out.tolist()


@dataclass
class CurveRun:
    """One curve of the study.

    Attributes
    ----------
    name, description : str
    degree, spans, n_disks : int
    envelope : float
        ``max |r'| / |c'|``.
    qs : list of int
    points : list of int
        Gauss points of ``Grid.gauss(knots, q, q)``: ``spans * q * q``.
    errors : dict of str to list of float
        ``KEYS`` -> errors at ``(q, q)``.
    k_nv : list of float
        K error at ``(GAUSS_U, nv = q)``: v refined alone from the rule's minimum.
    k_nu : list of float
        K error at ``(q, GAUSS_V)``: u refined alone from the rule's minimum.
    default : dict
        ``{"label", "points", "errors", "maxabs_K", "seconds"}`` at ``default_grid(curve)``
        (``maxabs_K``: ``max |K - K_ref| / max |K_ref|``).
    default_q, default_nv : int
        Points per knot span and across v of ``default_grid(curve)`` (from its shape).
    default_doubled : dict
        ``{"u", "v"}`` -> K error at ``(2 default_q, default_nv)`` and at
        ``(default_q, 2 default_nv)``: which direction limits the default.
    fd : dict
        The same at ``finite_difference_grid(curve)``.
    rates : dict of str to float
        ``KEYS`` -> :func:`geometric_rate` of the ``(q, q)`` errors.
    orders : dict of str to list of float
        ``KEYS`` -> :func:`local_orders` of the ``(q, q)`` errors.
    reference_self : float or None
    """

    name: str
    description: str
    degree: int
    spans: int
    n_disks: int
    envelope: float
    qs: list
    points: list
    errors: dict
    k_nv: list
    k_nu: list
    default: dict
    default_q: int
    default_nv: int
    default_doubled: dict
    fd: dict
    rates: dict
    orders: dict
    reference_self: float | None = None

    @property
    def default_on_ladder(self) -> bool:
        """True when the default grid is one of the ``(q, q)`` rules of the study."""
        return self.default_q == self.default_nv and self.default_q in self.qs

    @property
    def default_name(self) -> str:
        """``"7 per span x nv 4"``."""
        return f"{self.default_q} per span x nv {self.default_nv}"

    def factor_at(self, q: int, key: str = "K") -> float | None:
        """FD default's error over the ``(q, q)`` rule's (None if q is not in the study)."""
        if q not in self.qs:
            return None
        return self.fd["errors"][key] / self.errors[key][self.qs.index(q)]

    def factor(self, key: str = "K") -> float:
        """FD default's error over the Gauss default's (above 1: Gauss is more accurate)."""
        return self.fd["errors"][key] / self.default["errors"][key]

    def q_to_match_fd(self, key: str = "K") -> int | None:
        """Smallest q of the study whose ``(q, q)`` error is at most the FD default's."""
        target = self.fd["errors"][key]
        pairs = zip(self.qs, self.errors[key], strict=True)
        return next((q for q, e in pairs if e <= target), None)

    def table(self) -> str:
        rows = []
        for i, q in enumerate(self.qs):
            is_default = self.default_on_ladder and q == self.default_q
            label = f"**{q} (default)**" if is_default else str(q)
            rows.append(
                [label, self.points[i]]
                + [self.errors[k][i] for k in KEYS]
                + [self.k_nv[i], self.k_nu[i]]
            )
        if not self.default_on_ladder:
            d = self.default
            rows.append(
                [f"**default {self.default_name}**", d["points"]]
                + [d["errors"][k] for k in KEYS]
                + ["", ""]
            )
        fd = self.fd
        rows.append(
            [f"FD default {fd['label']}", fd["points"]] + [fd["errors"][k] for k in KEYS] + ["", ""]
        )
        rows.append(
            ["error factor per added point (fit)", ""] + [self.rates[k] for k in KEYS] + ["", ""]
        )
        head = ["q = nv", "points"] + [f"{k} error" for k in KEYS]
        head += [f"K at ({GAUSS_U}, nv = q)", f"K at (q, {GAUSS_V})"]
        return md_table(head, rows)


@dataclass
class GaussStudy:
    """The Gauss rules against the fine reference, and the same-rule implementation check.

    Attributes
    ----------
    runs : dict of str to CurveRun
    check : dict of str to list of float
        Curve label -> largest relative difference over M, D, K, f between the engine at
        ``Grid.gauss(knots, q, q)`` and ``fem_reference`` with the same rule, one per
        ``check_qs`` (empty without :mod:`fem_reference`).
    check_qs : list of int
    reference : str
    """

    runs: dict
    check: dict
    check_qs: list
    reference: str
    material: str = field(default="full_material()")

    @property
    def check_max(self) -> float:
        """Largest difference of the implementation check (nan if it was not run)."""
        values = [x for row in self.check.values() for x in row]
        return float(max(values)) if values else float("nan")

    def _summary_table(self) -> str:
        rows = []
        for r in self.runs.values():
            d, fd = r.default, r.fd
            match = r.q_to_match_fd("K")
            rows.append(
                [
                    r.name,
                    r.spans,
                    r.envelope,
                    f"{d['label']} ({r.default_name}): {d['points']}",
                    f"{fd['label']}: {fd['points']}",
                    fd["points"] / d["points"],
                    r.factor("M"),
                    r.factor("K"),
                    match if match is not None else f"> {max(r.qs)}",
                ]
            )
        head = [
            "curve",
            "spans",
            "max abs(r') / abs(c')",
            "Gauss default: points",
            "FD default: nodes",
            "nodes / points",
            "FD M error / Gauss M error",
            "FD K error / Gauss K error",
            "q = nv with K error <= FD K error",
        ]
        return md_table(head, rows)

    def _findings(self) -> list[str]:
        """What the per-curve summary table shows, in words (its numbers are not repeated)."""
        runs = list(self.runs.values())
        worse = [r for r in runs if r.factor("K") < 1]
        if worse:
            line = (
                "The Gauss default's K error is above the FD default's on "
                + _and(f"the {r.name}" for r in worse)
                + ", below it on the other curves."
            )
        else:
            line = "The Gauss default's K error is below the FD default's on every curve."
        smallest = min(runs, key=lambda r: r.factor("K"))
        line += (
            f" The margin is smallest on the {smallest.name} (nv = {smallest.default_nv}); "
            "'Where the error comes from' below says which direction limits it there."
        )
        raised = [
            r
            for r in runs
            if (r.default_q, r.default_nv) != (GAUSS_U, GAUSS_V) and r.factor_at(GAUSS_U)
        ]
        if raised and GAUSS_U == GAUSS_V:
            kept = [r.name for r in runs if (r.default_q, r.default_nv) == (GAUSS_U, GAUSS_V)]
            line += (
                f" With {GAUSS_U} x {GAUSS_V} points per span (the rule's minimum"
                + (", the default of the " + _and(kept) if kept else "")
                + ") the ratio FD K error / Gauss K error would be "
                + _and(f"{fmt(r.factor_at(GAUSS_U))} on the {r.name}" for r in raised)
                + ": that is what the extra points along u (few spans) and across v (large "
                "abs(r') / abs(c')) of `default_grid` buy."
            )
        maxabs = ", ".join(f"{r.name} {fmt(r.default['maxabs_K'])}" for r in runs)
        return [
            line,
            "",
            "In the relative max-abs entry norm (max abs(K - K_ref) / max abs(K_ref), the norm "
            f"the engine's docstrings quote) the Gauss default's K errors are: {maxabs}.",
        ]

    def _why(self) -> str:
        bent, fat = self.runs.get("bent cubic"), self.runs.get("fat cubic")
        parts = [
            "Where the error comes from: the integrands are polynomials in u times factors in "
            "T, N and 1/abs(c'(u)), and in v times powers of sqrt(1 - (v r'/abs(c'))^2). By the "
            "standard theory of Gauss quadrature (not measured here) the error for an analytic "
            "integrand falls geometrically in the number of points, at a rate set by how close "
            "its complex singularities (zeros of c'_x^2 + c'_y^2, the branch points "
            "v = +-abs(c')/r') come to the interval, relative to its length. Measured here is "
            "which direction limits."
        ]
        if bent is not None:
            i = len(bent.qs) - 1
            parts.append(
                f"The bent cubic has {bent.spans} spans for a strongly bent skeleton: at q = "
                f"{bent.qs[i]}, refining u alone (nv = {GAUSS_V}) gives K {fmt(bent.k_nu[i])}, "
                f"refining both {fmt(bent.errors['K'][i])}, refining v alone "
                f"(q = {GAUSS_U}) {fmt(bent.k_nv[i])}: its error is the u-direction's, which is "
                f"why `default_grid` puts at least {GAUSS_TOTAL} points along u "
                f"({bent.default_name} here)."
            )
        if fat is not None:
            i = len(fat.qs) - 1
            parts.append(
                f"On the fat cubic both directions limit from {GAUSS_U} x {GAUSS_V}: at q = "
                f"{fat.qs[i]}, u refined alone "
                f"leaves K at {fmt(fat.k_nu[i])}, v refined alone at {fmt(fat.k_nv[i])}, both "
                f"together reach {fmt(fat.errors['K'][i])}; at its default, {fat.default_name}, "
                + _limit(fat)
                + "."
            )
        parts.append(
            "The experiment-1 stroke is straight with constant parametric speed (disks at the "
            "Greville abscissae), so T, N and abs(c') are constant and only the smooth v-factor "
            "is not polynomial; the bench strand is straight with a constant radius (r' = 0) "
            "but evenly spaced control disks, so abs(c') varies along u."
        )
        return " ".join(parts)

    def _rates_text(self) -> str:
        out, growing, flat = [], [], []
        for r in self.runs.values():
            o = [x for x in r.orders["K"] if np.isfinite(x)]
            if len(o) >= 2:
                out.append(f"{r.name} " + ", ".join(fmt(x) for x in o))
                (growing if o[-1] > 1.5 * o[0] else flat).append(r.name)
        text = (
            "Rate: the last row of each table is exp(-slope) of a least-squares fit of "
            "ln(error) against q over the errors above "
            f"{fmt(RATE_FLOOR)} (a geometric rate: the factor the error falls by per added "
            "point per span). An algebraic rate C q^-p would give constant log-log slopes "
            "ln(e_q / e_q+1) / ln((q + 1) / q); measured for K, one per step in q (steps to "
            f"an error below {fmt(RATE_FLOOR)} left out): " + "; ".join(out) + "."
        )
        if growing:
            text += (
                " The last slope is more than 1.5 times the first on the "
                + _and(growing)
                + ": faster than any fixed power of q over this range."
            )
        if flat:
            text += " Not so on the " + _and(flat) + "."
        bumpy = [
            r.name
            for r in self.runs.values()
            if np.any(np.diff([x for x in r.orders["K"] if np.isfinite(x)]) < 0)
        ]
        if bumpy:
            text += " The slopes do not grow at every step on the " + _and(bumpy) + "."
        return text

    def to_markdown(self) -> str:
        out = [
            f"Reference: {self.reference}. Material: `{self.material}` (all seven densities "
            "distinct and nonzero) on every curve. Errors are relative: Frobenius for M, D, K, "
            "2-norm for the force vector of the non-uniform load "
            "`validation.references.force_field`. "
            "The Gauss grid `Grid.gauss(knots, q, nv)` has q points per knot span along u and nv "
            "across v; the default (`default_grid`) has "
            + rule_text()
            + ", so it depends on the curve (each table marks it, or gives it its own row when "
            "it is not one of the q = nv rules). 'points' counts the Gauss points "
            "(spans x q x nv), 'nodes' the FD grid's nodes: each is where J and its "
            "derivatives are evaluated.",
            "",
            "**Summary per curve** (Gauss default = `default_grid(curve)`, points per knot "
            "span x nv):",
            "",
            self._summary_table(),
            "",
            *self._findings(),
            "",
        ]
        selfs = {k: r.reference_self for k, r in self.runs.items() if r.reference_self is not None}
        if selfs:
            out += [
                "The reference's own change at order + 4 and refine + 1 "
                "(`fem_reference.convergence`): "
                + ", ".join(f"{k} {fmt(v)}" for k, v in selfs.items())
                + ".",
                "",
            ]
        for r in self.runs.values():
            out += [
                f"**{r.name}**: {r.description}; {r.n_disks} disks, degree {r.degree}. "
                "Assembly time "
                f"(best of 5): Gauss default {fmt(1e3 * r.default['seconds'])} ms, FD default "
                f"{fmt(1e3 * r.fd['seconds'])} ms.",
                "",
                r.table(),
                "",
            ]
        out += [self._why(), "", self._rates_text(), ""]
        if self.check:
            rows = [[name] + list(v) + [max(v)] for name, v in self.check.items()]
            out += [
                "**Implementation check**: the engine at `Grid.gauss(knots, q, q)` (jets, numpy "
                "`leggauss`) against `fem_reference.assemble(curve, material, order=2q-1, "
                "refine=0, v_elements=1)` and `fem_reference.distributed_force` with the same "
                "arguments: the same tensor Gauss rule (scikit-fem's `intorder = 2q - 1` has q "
                "points per direction) on one element per knot span, computed with sympy-derived "
                "derivatives of J. Largest relative difference over M, D, K and f:",
                "",
                md_table(["curve"] + [f"q = {q}" for q in self.check_qs] + ["max"], rows),
                "",
                f"Largest difference {fmt(self.check_max)}: the two implementations agree to "
                "round-off, so the errors above are the rule's, not the code's.",
            ]
        else:
            out += ["Implementation check not run: fem_reference is not importable."]
        return "\n".join(out)

    def plot(self, outdir: Path) -> list[Path]:
        outdir = Path(outdir)
        paths = []
        for key, r in self.runs.items():
            slug = key.replace(" ", "_").replace("-", "")
            series = {f"{k} (q = nv)": (r.qs, r.errors[k]) for k in ("M", "K", "f")}
            series[f"K, u at {GAUSS_U}, nv = q"] = (r.qs, r.k_nv)
            series[f"K, nv at {GAUSS_V}, u = q"] = (r.qs, r.k_nu)
            series[f"K at the default ({r.default_name})"] = (
                [r.default_q],
                [r.default["errors"]["K"]],
            )
            paths.append(
                semilogy(
                    outdir / f"gauss_{slug}.png",
                    series,
                    "Gauss points per knot span q",
                    "relative error vs fem_reference",
                    f"Gauss assembly, {r.name} (dotted: default, {r.default_name})",
                    levels={
                        f"FD default {r.fd['label']}: K": r.fd["errors"]["K"],
                        "FD default: M": r.fd["errors"]["M"],
                    },
                    mark_x=r.default_q,
                )
            )
        return paths


def _run_curve(name: str, ref: FineReference, qs: Sequence[int], material: Material) -> CurveRun:
    build, description = CURVES[name]
    curve = build()
    target = ref.assemble(curve, material)
    spans = n_spans(curve)
    diag = [engine_errors(curve, material, Grid.gauss(curve.knots, q, q), target) for q in qs]
    errors = {k: [e[k] for e in diag] for k in KEYS}
    k_nv = [
        engine_errors(curve, material, Grid.gauss(curve.knots, GAUSS_U, q), target)["K"] for q in qs
    ]
    k_nu = [
        engine_errors(curve, material, Grid.gauss(curve.knots, q, GAUSS_V), target)["K"] for q in qs
    ]

    grid = default_grid(curve)
    default_q, default_nv = grid.shape[0] // spans, grid.shape[1]

    def at(grid) -> dict:
        nu, nv = grid.shape
        k = dense(assemble(curve, material, grid=grid).K)
        k_ref = dense(target["K"])
        return {
            "label": grid_label(grid),
            "points": nu * nv,
            "errors": engine_errors(curve, material, grid, target),
            "maxabs_K": float(np.abs(k - k_ref).max() / np.abs(k_ref).max()),
            "seconds": best_time(curve, material, grid),
        }

    return CurveRun(
        name=name,
        description=description,
        degree=curve.degree,
        spans=spans,
        n_disks=curve.n_disks,
        envelope=sampled_envelope_ratio(curve),
        qs=list(qs),
        points=[spans * q * q for q in qs],
        errors=errors,
        k_nv=k_nv,
        k_nu=k_nu,
        default=at(grid),
        default_q=default_q,
        default_nv=default_nv,
        default_doubled={
            "u": engine_errors(
                curve, material, Grid.gauss(curve.knots, 2 * default_q, default_nv), target
            )["K"],
            "v": engine_errors(
                curve, material, Grid.gauss(curve.knots, default_q, 2 * default_nv), target
            )["K"],
        },
        fd=at(finite_difference_grid(curve)),
        rates={k: geometric_rate(qs, errors[k]) for k in KEYS},
        orders={k: local_orders(qs, errors[k]) for k in KEYS},
        reference_self=ref.self_error(curve, material),
    )


def same_rule_difference(curve: DiskBSpline, material: Material, q: int, fem) -> float:
    """Largest relative difference over M, D, K, f: engine ``Grid.gauss(knots, q, q)`` against
    ``fem_reference`` at ``order = 2q - 1, refine = 0, v_elements = 1``."""
    a = assemble(curve, material, grid=Grid.gauss(curve.knots, q, q))
    kw = {"order": 2 * q - 1, "refine": 0, "v_elements": 1}
    b = fem.assemble(curve, material, **kw)
    f = fem.distributed_force(curve, force_field, **kw)
    diffs = [relative_error(getattr(a, k), getattr(b, k)) for k in ("M", "D", "K")]
    diffs.append(relative_error(a.distributed_force(force_field), f))
    return float(max(diffs))


def gauss_rules(
    curves: Sequence[str] = tuple(CURVES),
    qs: Sequence[int] = QS,
    check_degrees: Sequence[int] = CHECK_DEGREES,
    check_qs: Sequence[int] = QS,
    use_fem: bool = True,
) -> GaussStudy:
    """Errors of the Gauss rules against the fine reference, and the same-rule check.

    Parameters
    ----------
    curves : sequence of str
        Keys of :data:`CURVES`.
    qs : sequence of int
        Gauss points per span (and across v).
    check_degrees : sequence of int
        Degrees of the bent curve in the implementation check (the fat cubic is added).
    check_qs : sequence of int
        Rules of the implementation check.
    use_fem : bool
        Use :mod:`fem_reference` if importable.

    Returns
    -------
    GaussStudy
    """
    ref = FineReference(use_fem)
    material = full_material()
    runs = {name: _run_curve(name, ref, qs, material) for name in curves}
    check = {}
    if ref.exact:
        cases = [(f"bent, degree {d}", bent_curve(d)) for d in check_degrees]
        cases.append(("fat cubic", fat_curve(3)))
        for label, curve in cases:
            check[label] = [same_rule_difference(curve, material, q, ref.fem) for q in check_qs]
    return GaussStudy(runs=runs, check=check, check_qs=list(check_qs), reference=ref.name)
