"""Tests of the independent scikit-fem quadrature reference (``fem_reference``).

The exact derivatives of J are checked against complex-step and finite differences, the
matrices against identities (symmetry, PSD, translation, ``U = 1/2 p^T K p``) and against
closed forms for a straight curve of constant radius, and the default quadrature against
a finer one.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import quad_vec
from scipy.interpolate import BSpline

import fem_reference as fr
from ddbsc import DiskBSpline, Material

MATERIAL = Material(mu=1.3, gamma=0.4, alpha=(1.0, 2.0), beta=(0.1, 0.2, 0.3))


def _curvy() -> DiskBSpline:
    """A cubic S-shaped curve with varying radius; |c''|/|c'| reaches about 40."""
    u = np.linspace(0.0, 1.0, 8)
    return DiskBSpline(np.c_[3 * u, 0.6 * np.sin(2.5 * np.pi * u), 0.15 + 0.08 * np.cos(3 * u)])


CURVES = {
    "cubic": _curvy(),
    "zigzag": DiskBSpline(
        [[0, 0, 0.1], [1, 1, 0.15], [2, -1, 0.2], [3, 1, 0.15], [4, -1, 0.1], [5, 0, 0.1]]
    ),
    "quadratic": DiskBSpline(
        [[0, 0, 0.1], [1, 1, 0.15], [2, 0.5, 0.2], [3, 1, 0.15], [4, 0, 0.1]],
        degree=2,
        knots=[0, 0, 0, 0.2, 0.7, 1, 1, 1],
    ),
    "fat": DiskBSpline([[0, 0, 0.5], [1, 0.3, 0.8], [2, 0, 0.9], [3, 0.3, 0.5]]),
    # max |r'|/|c'| = 0.67: the automatic v-grading matters
    "tapered": DiskBSpline([[0, 0, 0.2], [1, 0.3, 0.5], [2, 0, 1.0], [3, 0.3, 0.3]]),
    "linear": DiskBSpline([[0, 0, 0.1], [1, 1, 0.15], [2, 0.5, 0.2], [3, 1, 0.15]], degree=1),
    # a double and a triple (C0) interior knot
    "repeated": DiskBSpline(
        [
            [0, 0, 0.1],
            [1, 0.8, 0.15],
            [2, 0.2, 0.2],
            [3, 1, 0.2],
            [4, 0, 0.15],
            [5, 0.6, 0.1],
            [6, 0, 0.1],
            [7, 0.5, 0.1],
            [8, 0.2, 0.1],
        ],
        knots=[0, 0, 0, 0, 0.3, 0.3, 0.6, 0.6, 0.6, 1, 1, 1, 1],
    ),
}


def _interior_points(curve, n=40, margin=0.02, seed=0):
    """Random (u, v) at least ``margin`` (relative) away from every knot and from v = +-1."""
    rng = np.random.default_rng(seed)
    lo, hi = curve.domain
    knots = np.unique(curve.knots)
    u = []
    while len(u) < n:
        x = rng.uniform(lo, hi)
        if np.min(np.abs(knots - x)) > margin * (hi - lo):
            u.append(x)
    return np.array(u), rng.uniform(-1 + margin, 1 - margin, n)


def _d4(func, x, h):
    """Fourth-order central difference of ``func`` at ``x``."""
    return (-func(x + 2 * h) + 8 * func(x + h) - 8 * func(x - h) + func(x - 2 * h)) / (12 * h)


# -- geometry and exact derivatives -------------------------------------------------------------
@pytest.mark.parametrize("name", sorted(CURVES))
def test_jacobian_is_complex_step_of_s(name):
    curve = CURVES[name]
    u, v = _interior_points(curve, 15)
    jac = fr.jacobian(curve, u, v)
    h = 1e-30
    disks = curve.disks.astype(complex)
    for k in range(3 * curve.n_disks):
        pert = disks.copy().ravel()
        pert[k] += 1j * h
        s = fr.region_derivatives(curve, u, v, disks=pert.reshape(-1, 3))["s"]
        np.testing.assert_allclose(s.imag / h, jac[..., k], rtol=0, atol=1e-13)
    # and s = J p (Prop. 1), and the independent engine agrees on s and J
    s = fr.region_derivatives(curve, u, v)["s"]
    np.testing.assert_allclose(jac @ curve.p, s, rtol=0, atol=1e-13)
    np.testing.assert_allclose(s, curve.evaluate(u, v), rtol=0, atol=1e-13)
    np.testing.assert_allclose(jac, curve.jacobian(u, v), rtol=0, atol=1e-13)


# derivative name, lower derivative it is the difference of, direction
DIFFERENCES = [
    ("Ju", "J", "u"),
    ("Jv", "J", "v"),
    ("Juu", "Ju", "u"),
    ("Juv", "Ju", "v"),
    ("Juv", "Jv", "u"),
    ("Jvv", "Jv", "v"),
]


@pytest.mark.parametrize("name", ["cubic", "quadratic", "fat", "repeated"])
@pytest.mark.parametrize(("high", "low", "direction"), DIFFERENCES)
def test_exact_jacobian_derivatives_match_finite_differences(name, high, low, direction):
    curve = CURVES[name]
    u, v = _interior_points(curve, 20, seed=1)
    exact = fr.jacobian(curve, u, v, high)
    if direction == "u":
        fd = _d4(lambda x: fr.jacobian(curve, x, v, low), u, 1e-4)
    else:
        fd = _d4(lambda y: fr.jacobian(curve, u, y, low), v, 1e-4)
    scale = np.abs(exact).max()
    assert scale > 0
    np.testing.assert_allclose(fd, exact, rtol=0, atol=1e-7 * scale)


@pytest.mark.parametrize("name", ["cubic", "quadratic", "fat", "repeated"])
def test_region_derivatives_match_finite_differences_and_euler(name):
    curve = CURVES[name]
    u, v = _interior_points(curve, 20, seed=2)
    ds = fr.region_derivatives(curve, u, v)
    checks = [("su", "s", "u"), ("sv", "s", "v"), ("suu", "su", "u")]
    checks += [("suv", "su", "v"), ("svv", "sv", "v")]
    for high, low, direction in checks:
        if direction == "u":
            fd = _d4(lambda x, low=low: fr.region_derivatives(curve, x, v)[low], u, 1e-4)
        else:
            fd = _d4(lambda y, low=low: fr.region_derivatives(curve, u, y)[low], v, 1e-4)
        scale = np.abs(ds[high]).max()
        np.testing.assert_allclose(fd, ds[high], rtol=0, atol=1e-7 * scale, err_msg=high)
    # s_u = J_u p, ... : the identity behind U = 1/2 p^T K p (Euler, degree-1 homogeneity)
    p = curve.p
    for key, jname in [("su", "Ju"), ("sv", "Jv"), ("suu", "Juu"), ("suv", "Juv"), ("svv", "Jvv")]:
        np.testing.assert_allclose(
            fr.jacobian(curve, u, v, jname) @ p, ds[key], rtol=0, atol=1e-12, err_msg=key
        )


def test_basis_derivatives_partition_of_unity():
    curve = CURVES["quadratic"]
    u, _ = _interior_points(curve, 30)
    ders = fr.basis_derivatives(curve, u)
    np.testing.assert_allclose(ders[0].sum(-1), 1.0, atol=1e-14)
    np.testing.assert_allclose(ders[1:].sum(-1), 0.0, atol=1e-11)
    assert np.all(ders[3] == 0.0)  # degree 2


# -- matrices --------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def assemblies():
    return {name: fr.assemble(curve, MATERIAL) for name, curve in CURVES.items()}


@pytest.mark.parametrize("name", sorted(CURVES))
def test_matrices_symmetric_psd_and_translation_invariant(assemblies, name):
    asm = assemblies[name]
    n = CURVES[name].n_disks
    for key in ("M", "D", "K"):
        a = getattr(asm, key).toarray()
        assert a.shape == (3 * n, 3 * n)
        np.testing.assert_allclose(a, a.T, rtol=0, atol=1e-13 * np.abs(a).max())
        eig = np.linalg.eigvalsh(0.5 * (a + a.T))
        assert eig.min() >= -1e-12 * eig.max(), key
    assert np.linalg.eigvalsh(asm.M.toarray()).min() > 0  # M is positive definite
    # a rigid translation has no strain: K t = 0
    k = asm.K.toarray()
    for axis in (0, 1):
        t = np.zeros(3 * n)
        t[axis::3] = 1.0
        assert np.linalg.norm(k @ t) <= 1e-12 * np.linalg.norm(k) * np.linalg.norm(t)
    # local support: disks further apart than the degree do not couple
    degree = CURVES[name].degree
    m = asm.M.toarray()
    for i in range(n):
        for j in range(n):
            if abs(i - j) > degree:
                assert np.all(m[3 * i : 3 * i + 3, 3 * j : 3 * j + 3] == 0.0)


@pytest.mark.parametrize("name", sorted(CURVES))
def test_energy_is_half_pKp(assemblies, name):
    curve = CURVES[name]
    direct = fr.energy(curve, MATERIAL)
    quadratic = assemblies[name].potential(curve.p)
    assert direct > 0
    assert abs(direct - quadratic) <= 1e-10 * abs(direct)


def test_energy_is_half_pKp_with_varying_densities():
    curve = CURVES["cubic"]
    material = Material(
        mu=1.0,
        alpha=(lambda u, v: 1 + u * v**2, lambda u, v: 2 + np.sin(3 * u)),
        beta=(lambda u, v: 0.1 + u, 0.2, lambda u, v: 0.3 * (1 + v**2)),
    )
    direct = fr.energy(curve, material)
    quadratic = fr.assemble(curve, material).potential(curve.p)
    assert abs(direct - quadratic) <= 1e-10 * abs(direct)


def test_terms_add_up_and_zero_densities_are_skipped(assemblies):
    asm = assemblies["cubic"]
    assert set(asm.K_terms) == {name for name, _ in fr.STIFFNESS_TERMS}
    total = sum(term.toarray() for term in asm.K_terms.values())
    np.testing.assert_allclose(total, asm.K.toarray(), rtol=0, atol=1e-14 * np.abs(total).max())
    only_mass = fr.assemble(CURVES["cubic"], Material(mu=1.0))
    assert only_mass.K.nnz == 0 and only_mass.D.nnz == 0 and only_mass.K_terms == {}


@pytest.mark.parametrize("name", sorted(CURVES))
def test_default_quadrature_converged(name):
    """Default (order, refine) against (order + 4, refine + 1): below 1e-8 relative."""
    errors = fr.convergence(CURVES[name], MATERIAL)
    assert max(errors.values()) < 1e-8, errors


def test_default_matches_adaptive_integration():
    """M and K against scipy's adaptive Gauss-Kronrod in u (per knot span) times a 40-point
    Gauss-Legendre rule in v: nothing shared with the scikit-fem quadrature but J."""
    curve = CURVES["cubic"]
    coefficients = dict(alpha11=1.0, alpha22=2.0, beta11=0.1, beta12=0.2, beta22=0.3)
    material = Material(mu=1.3, alpha=(1.0, 2.0), beta=(0.1, 0.2, 0.3))
    xv, wv = np.polynomial.legendre.leggauss(40)

    def integrand(u):
        uu = np.full_like(xv, u)
        jac = fr.jacobian(curve, uu, xv)
        mass = 1.3 * np.einsum("q,qai,qaj->ij", wv, jac, jac)
        stiff = 0.0
        for density, name in fr.STIFFNESS_TERMS:
            jd = fr.jacobian(curve, uu, xv, name)
            stiff = stiff + coefficients[density] * np.einsum("q,qai,qaj->ij", wv, jd, jd)
        return np.stack([mass, stiff])

    breaks = np.unique(curve.knots)
    exact = sum(
        quad_vec(integrand, a, b, epsabs=0, epsrel=1e-11, norm="max")[0]
        for a, b in zip(breaks[:-1], breaks[1:], strict=True)
    )
    asm = fr.assemble(curve, material)
    for k, key in enumerate(("M", "K")):
        a = getattr(asm, key).toarray()
        assert np.linalg.norm(a - exact[k]) <= 1e-9 * np.linalg.norm(exact[k]), key


def test_order_study_decreases():
    study = fr.order_study(CURVES["cubic"], MATERIAL, orders=(4, 8, 12))
    assert study["orders"] == [4, 8, 12]
    assert study["reference"] == (16, fr.DEFAULT_REFINE + 1)
    for key in ("M", "D", "K"):
        err = study[key]
        assert err[0] > err[1] > err[2], (key, err)
    assert study["K"][0] > 1e-6  # low orders really are worse: the study measures something


# -- closed forms for a straight curve of constant radius -------------------------------------
KNOTS = np.array([0, 0, 0, 0, 0.3, 0.5, 1, 1, 1, 1.0])
LENGTH, RADIUS = 2.5, 0.2


def _straight() -> DiskBSpline:
    """Skeleton c(u) = (LENGTH u, 0) exactly (Greville abscissae), constant radius."""
    degree = 3
    n = len(KNOTS) - degree - 1
    greville = np.array([KNOTS[i + 1 : i + degree + 1].mean() for i in range(n)])
    return DiskBSpline(np.c_[LENGTH * greville, np.zeros(n), np.full(n, RADIUS)], degree, KNOTS)


def _gram(a: int, b: int) -> np.ndarray:
    """``G[i, j] = int N_i^(a) N_j^(b) du`` from scipy basis elements, Gauss per span."""
    degree, n = 3, len(KNOTS) - 4
    x, w = np.polynomial.legendre.leggauss(10)
    breaks = np.unique(KNOTS)
    pts = np.concatenate(
        [(lo + hi) / 2 + (hi - lo) / 2 * x for lo, hi in zip(breaks[:-1], breaks[1:], strict=True)]
    )
    wts = np.concatenate(
        [(hi - lo) / 2 * w for lo, hi in zip(breaks[:-1], breaks[1:], strict=True)]
    )
    values = {}
    for d in {a, b}:
        cols = []
        for i in range(n):
            element = BSpline.basis_element(KNOTS[i : i + degree + 2], extrapolate=False)
            cols.append(np.nan_to_num(element(pts, nu=d)))
        values[d] = np.array(cols)
    return (values[a] * wts) @ values[b].T


def _blocks(n, xx=0.0, xr=0.0, yy=0.0, rr=0.0) -> np.ndarray:
    out = np.zeros((3 * n, 3 * n))
    out[0::3, 0::3] = xx
    out[0::3, 2::3] = xr
    out[2::3, 0::3] = np.transpose(xr)
    out[1::3, 1::3] = yy
    out[2::3, 2::3] = rr
    return out


def test_straight_curve_mass_matrix_closed_form():
    """J columns: x_i -> [N_i, 0], y_i -> [-v r N_i'/L, N_i], r_i -> [-v^2 r N_i'/L, v N_i]."""
    curve = _straight()
    mu = 1.7
    asm = fr.assemble(curve, Material(mu=mu))
    g00, g01, g11 = _gram(0, 0), _gram(0, 1), _gram(1, 1)
    q = RADIUS / LENGTH
    expected = mu * _blocks(
        curve.n_disks,
        xx=2 * g00,
        xr=-2 / 3 * q * g01,
        yy=2 * g00 + 2 / 3 * q**2 * g11,
        rr=2 / 5 * q**2 * g11 + 2 / 3 * g00,
    )
    np.testing.assert_allclose(asm.M.toarray(), expected, rtol=0, atol=1e-13)


def test_straight_curve_stiffness_closed_forms():
    """Each term of eq. (17) on the straight curve, from the J columns differentiated by hand."""
    curve = _straight()
    n, q = curve.n_disks, RADIUS / LENGTH
    g = {(a, b): _gram(a, b) for a in range(4) for b in range(a, 4)}
    expected = {
        # J_u: x -> [N', 0], y -> [-v q N'', N'], r -> [-v^2 q N'', v N']
        "alpha11": _blocks(
            n,
            xx=2 * g[1, 1],
            xr=-2 / 3 * q * g[1, 2],
            yy=2 * g[1, 1] + 2 / 3 * q**2 * g[2, 2],
            rr=2 / 5 * q**2 * g[2, 2] + 2 / 3 * g[1, 1],
        ),
        # J_v: x -> 0, y -> [-q N', 0], r -> [-2 v q N', N]; the y-r coupling is -2 q^2 N'N' v
        "alpha22": _blocks(n, yy=2 * q**2 * g[1, 1], rr=8 / 3 * q**2 * g[1, 1] + 2 * g[0, 0]),
        # J_uu: as J_u with one more derivative
        "beta11": _blocks(
            n,
            xx=2 * g[2, 2],
            xr=-2 / 3 * q * g[2, 3],
            yy=2 * g[2, 2] + 2 / 3 * q**2 * g[3, 3],
            rr=2 / 5 * q**2 * g[3, 3] + 2 / 3 * g[2, 2],
        ),
        # J_uv: x -> 0, y -> [-q N'', 0], r -> [-2 v q N'', N']
        "beta12": _blocks(n, yy=2 * q**2 * g[2, 2], rr=8 / 3 * q**2 * g[2, 2] + 2 * g[1, 1]),
        # J_vv: x -> 0, y -> 0, r -> [-2 q N', 0]
        "beta22": _blocks(n, rr=8 * q**2 * g[1, 1]),
    }
    # The y-r coupling of alpha22: int (q N_i')(2 v q N_j') dv = 0 (odd in v); likewise beta12.
    asm = fr.assemble(curve, Material(mu=1.0, alpha=(1.0, 1.0), beta=(1.0, 1.0, 1.0)))
    for name, matrix in expected.items():
        np.testing.assert_allclose(
            asm.K_terms[name].toarray(), matrix, rtol=0, atol=1e-12, err_msg=name
        )


def test_straight_curve_distributed_force():
    curve = _straight()
    fx, fy = 0.7, -3.0
    force = fr.distributed_force(curve, [fx, fy])
    integral = (KNOTS[4:] - KNOTS[:-4]) / 4  # int N_i du for a cubic
    n = curve.n_disks
    dn = np.zeros(n)
    dn[0], dn[-1] = -1.0, 1.0  # int N_i' du = N_i(1) - N_i(0)
    np.testing.assert_allclose(force[0::3], 2 * fx * integral, atol=1e-14)
    np.testing.assert_allclose(force[1::3], 2 * fy * integral, atol=1e-14)
    np.testing.assert_allclose(force[2::3], -2 / 3 * fx * RADIUS / LENGTH * dn, atol=1e-14)
    same = fr.distributed_force(curve, lambda u, v: np.broadcast_to([fx, fy], u.shape + (2,)))
    np.testing.assert_allclose(same, force, atol=1e-15)


def test_distributed_force_translation_identity():
    """Sum over disks of the x (y) components is int f_x (f_y): sum_i ds/dx_i = e_x."""
    curve = CURVES["cubic"]

    def load(u, v):
        return np.stack([1 + u * v**2, np.cos(u)], axis=-1)

    force = fr.distributed_force(curve, load)
    assert force[0::3].sum() == pytest.approx(2 + 1 / 3, rel=1e-13)
    assert force[1::3].sum() == pytest.approx(2 * np.sin(1.0), rel=1e-13)


# -- densities -----------------------------------------------------------------------------------
def test_grid_densities_interpolate_linearly():
    """A bilinear density given on the engine grid equals the same density as a callable."""
    curve = CURVES["cubic"]
    lo, hi = curve.domain
    uu, vv = np.meshgrid(np.linspace(lo, hi, 21), np.linspace(-1, 1, 9), indexing="ij")

    def dens(u, v):
        return 1 + u + 0.5 * v + 0.25 * u * v

    on_grid = fr.assemble(curve, Material(mu=dens(uu, vv), alpha=dens(uu, vv)))
    callable_ = fr.assemble(curve, Material(mu=dens, alpha=dens))
    for key in ("M", "K"):
        a, b = getattr(on_grid, key).toarray(), getattr(callable_, key).toarray()
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-13 * np.abs(b).max())


def test_input_errors():
    curve = CURVES["cubic"]
    with pytest.raises(ValueError, match="order"):
        fr.assemble(curve, MATERIAL, order=0)
    with pytest.raises(ValueError, match="refine"):
        fr.quadrature(curve, refine=-1)
    with pytest.raises(ValueError, match="shape"):
        fr.distributed_force(curve, [1.0, 2.0, 3.0])
    with pytest.raises(ValueError, match="name"):
        fr.jacobian(curve, 0.5, 0.0, "Jw")
    with pytest.raises(ValueError, match="density"):
        fr.density_values(MATERIAL, "rho", curve, np.zeros(2), np.zeros(2))


def test_quadrature_mesh_is_knot_aligned():
    curve = CURVES["quadratic"]
    quad = fr.quadrature(curve, order=6, refine=2, v_elements=2)
    # every element lies inside one knot span, and that span's active disks are `first`
    xs = quad.mesh.p[0, quad.mesh.t]
    lo, hi = xs.min(axis=0), xs.max(axis=0)
    knots = np.unique(curve.knots)
    for a, b in zip(lo, hi, strict=True):
        assert not np.any((knots > a + 1e-14) & (knots < b - 1e-14))
    assert quad.n_elements == 3 * 4 * 2
    assert quad.dx.sum() == pytest.approx(2.0, rel=1e-14)
    ders = fr.basis_derivatives(curve, quad.u)[0]  # (ne, nq, N)
    active = ders > 1e-14
    for e in range(quad.n_elements):
        cols = np.flatnonzero(active[e].any(axis=0))
        assert cols.min() >= quad.first[e] and cols.max() <= quad.first[e] + curve.degree


def test_v_breakpoints_grade_towards_the_envelope():
    assert np.array_equal(fr.v_breakpoints(CURVES["cubic"]), [-1.0, 1.0])
    np.testing.assert_allclose(fr.v_breakpoints(CURVES["cubic"], 4), [-1, -0.5, 0, 0.5, 1])
    ratio = fr.envelope_ratio(CURVES["tapered"])
    assert 0.6 < ratio < 0.7
    breaks = fr.v_breakpoints(CURVES["tapered"])
    np.testing.assert_allclose(breaks, [-1, -0.75, -0.5, 0, 0.5, 0.75, 1])
    assert 1 - breaks[-2] <= 1 / ratio - 1  # last element no longer than the gap d
    with pytest.raises(ValueError, match="v_elements"):
        fr.v_breakpoints(CURVES["cubic"], 0)
