"""Tests of the reference tangent stiffness ``H = d(K(p) p)/dp = K + G``, the load stiffness and
the rest-shape energy with its gradient and Hessian.

``fem_reference`` is held to its own force: ``H`` against complex steps of
``fem_reference.elastic_force`` (``K(p) p``) and the load stiffness against complex steps of
``fem_reference.load_force``, on random valid curves of degrees 2 to 5, thin and fat; then to
identities that do not involve a derivative code at all (symmetry, Euler's ``H p = K p``,
translation and rotation invariance, second differences of ``fem_reference.energy``, which
integrates ``|D s|^2`` directly), and to convergence in the quadrature. None of these uses the
engine; one test then holds the engine's tangent (with and without load stiffness) to this one
at the engine's own Gauss rule.

The rest-shape energy (``fem_reference.rest_energy``): zero energy and force at every proper
rigid motion of the rest shape, its force the complex-step gradient of the energy and its
tangent the complex-step Jacobian of the force, rotation covariance, the closed form of a bent
strand, and the rod densities against the stretch, bending, kinetic and damping energies of a
rod.
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import MAX_TURN, polygon_disks
from scipy.linalg import eigh

import fem_reference as fr
from ddbsc import DiskBSpline, Material

MATERIAL = Material(mu=1.3, gamma=0.4, alpha=(1.0, 2.0), beta=(0.1, 0.2, 0.3))
#: Table 1 of the paper.
TABLE1 = Material(mu=30, gamma=10, alpha=40, beta=10)
#: A cheap fixed rule: the identities hold for every fixed rule, so they are tested on this.
RULE = {"order": 8, "refine": 1}
#: The fat cubic of the brief (max |r'|/|c'| = 0.67).
FAT_CUBIC = [[0, 0, 0.2], [1, 0.3, 0.5], [2, 0, 1.0], [3, 0.3, 0.3]]
LOADS = {"force": [0.3, -1.0], "gravity": [0.2, -9.81]}


def random_curve(seed: int, degree: int, ratio: float) -> DiskBSpline:
    """A random valid curve of ``degree`` with ``max |r'|/|c'|`` scaled to ``ratio``.

    A control polygon of legs in [1, 2] turning by at most 30 degrees per vertex (as in
    ``conftest``), random radii, random clamped knots (a repeated one for degree >= 3) on a
    shifted domain; then every radius is scaled so that the envelope ratio is ``ratio``.
    """
    rng = np.random.default_rng(seed)
    n = degree + 1 + int(rng.integers(1, 4))
    legs = rng.uniform(1.0, 2.0, n - 1)
    turns = rng.uniform(-MAX_TURN, MAX_TURN, n - 2)
    radii = np.clip(
        0.6 + np.concatenate([[0.0], np.cumsum(rng.uniform(-0.3, 0.3, n - 1))]), 0.1, None
    )
    disks = polygon_disks(rng.uniform(-3, 3, 2), rng.uniform(-np.pi, np.pi), legs, turns, radii)
    gaps = rng.uniform(1.0, 3.0, n - degree)
    inner = np.cumsum(gaps)[:-1] / gaps.sum()
    if degree >= 3 and inner.size >= 2:
        inner[1] = inner[0]  # a double knot
    lo = float(rng.uniform(-1.0, 1.0))
    knots = lo + 2.0 * np.concatenate([np.zeros(degree + 1), inner, np.ones(degree + 1)])
    curve = DiskBSpline(disks, degree, knots)
    disks[:, 2] *= ratio / fr.envelope_ratio(curve)
    return DiskBSpline(disks, degree, knots)


CASES = [(degree, ratio) for degree in (2, 3, 4, 5) for ratio in (0.1, 0.6)]


def _complex_jacobian(func, curve, step=1e-30):
    """``d func(disks) / dp`` (shape func.shape + (3N,)) by complex steps."""
    p = curve.disks.astype(complex).ravel()
    columns = []
    for k in range(p.size):
        q = p.copy()
        q[k] += 1j * step
        columns.append(np.asarray(func(q.reshape(-1, 3))).imag / step)
    return np.stack(columns, axis=-1)


def _rotation_generator(n: int) -> np.ndarray:
    """``W`` with ``W p`` the velocity of ``p`` under a unit rotation rate about the origin."""
    out = np.zeros((3 * n, 3 * n))
    for i in range(n):
        out[3 * i, 3 * i + 1] = -1.0
        out[3 * i + 1, 3 * i] = 1.0
    return out


def _rotated(curve, angle: float, shift=(0.0, 0.0)) -> DiskBSpline:
    c, s = np.cos(angle), np.sin(angle)
    disks = curve.disks.copy()
    disks[:, :2] = disks[:, :2] @ np.array([[c, s], [-s, c]]) + shift
    return DiskBSpline(disks, curve.degree, curve.knots)


# -- the tangent against its own force -------------------------------------------------------
@pytest.mark.parametrize(("degree", "ratio"), CASES)
def test_tangent_is_complex_step_of_the_force(degree, ratio):
    curve = random_curve(10 * degree + int(10 * ratio), degree, ratio)
    assert fr.envelope_ratio(curve) == pytest.approx(ratio, rel=1e-12)
    h = fr.tangent(curve, MATERIAL, **RULE)
    want = _complex_jacobian(lambda d: fr.elastic_force(curve, MATERIAL, **RULE, disks=d), curve)
    scale = np.abs(h).max()
    assert np.abs(h - want).max() <= 1e-12 * scale
    assert np.abs(h - h.T).max() <= 1e-13 * scale
    # the force is K(p) p, and Euler (U homogeneous of degree 2 in p): H p = K p, i.e. G p = 0
    k = fr.assemble(curve, MATERIAL, **RULE).K
    force = fr.elastic_force(curve, MATERIAL, **RULE)
    np.testing.assert_allclose(force, k @ curve.p, rtol=0, atol=1e-13 * np.abs(force).max())
    np.testing.assert_allclose(h @ curve.p, force, rtol=0, atol=1e-12 * np.abs(force).max())
    g = fr.geometric_stiffness(curve, MATERIAL, **RULE)
    assert np.linalg.norm(g) > 1e-3 * np.linalg.norm(k.toarray())  # G is not negligible


@pytest.mark.parametrize("term", [name for name, _ in fr.STIFFNESS_TERMS])
def test_each_term_of_the_tangent_is_complex_step_of_its_force(term):
    """Term by term (a single density nonzero), with a density varying in u and v."""
    curve = random_curve(7, 3, 0.6)
    values = dict.fromkeys(("alpha11", "alpha22", "beta11", "beta12", "beta22"), 0.0)
    values[term] = lambda u, v: 1.0 + 0.3 * u**2 + 0.2 * v + 0.1 * v**2
    material = Material(
        mu=1.0,
        alpha=(values["alpha11"], values["alpha22"]),
        beta=(values["beta11"], values["beta12"], values["beta22"]),
    )
    h = fr.tangent(curve, material, **RULE)
    want = _complex_jacobian(lambda d: fr.elastic_force(curve, material, **RULE, disks=d), curve)
    assert np.abs(h - want).max() <= 1e-12 * np.abs(h).max()
    assert np.abs(h - h.T).max() <= 1e-13 * np.abs(h).max()


@pytest.mark.parametrize("seed", range(3))
def test_tangent_is_the_second_difference_of_the_energy(seed):
    """``d^T H d`` against fourth-order second differences of ``fr.energy`` along random
    directions: the energy integrates ``|D s|^2`` from the region's own derivatives, without
    J, K or any Hessian coefficient."""
    curve = random_curve(100 + seed, 3, 0.5)
    rule = dict(RULE, v_elements=6)  # a fixed mesh: the graded one would follow p
    h = fr.tangent(curve, MATERIAL, **rule)
    rng = np.random.default_rng(seed)
    step = 2e-3
    for _ in range(3):
        d = rng.standard_normal(curve.p.size)
        d /= np.linalg.norm(d)
        e = [
            fr.energy(curve.with_p(curve.p + t * step * d), MATERIAL, **rule) for t in range(-2, 3)
        ]
        second = (-e[0] + 16 * e[1] - 30 * e[2] + 16 * e[3] - e[4]) / (12 * step**2)
        assert second == pytest.approx(d @ h @ d, rel=1e-7, abs=1e-7 * np.abs(h).max())


@pytest.mark.parametrize("ratio", [0.1, 0.6])
def test_tangent_is_rigid_motion_invariant(ratio):
    """U(R p + t) = U(p): H t = 0, H (W p) = W F (differentiate F(R p) = R F(p) in the angle) and
    H(R p) = R H(p) R^T, for a random angle and exactly 90 and 180 degrees."""
    curve = random_curve(3, 4, ratio)
    n = curve.n_disks
    h = fr.tangent(curve, MATERIAL, **RULE)
    force = fr.elastic_force(curve, MATERIAL, **RULE)
    scale = np.abs(h).max() * np.abs(curve.p).max()
    for axis in (0, 1):
        t = np.zeros(3 * n)
        t[axis::3] = 1.0
        assert np.abs(h @ t).max() <= 1e-12 * np.abs(h).max()
    w = _rotation_generator(n)
    np.testing.assert_allclose(h @ (w @ curve.p), w @ force, rtol=0, atol=1e-12 * scale)
    for angle in (0.83, np.pi / 2, np.pi):
        moved = _rotated(curve, angle, (1.5, -2.0))
        rot = np.eye(3 * n)
        c, s = np.cos(angle), np.sin(angle)
        for i in range(n):
            rot[3 * i : 3 * i + 2, 3 * i : 3 * i + 2] = [[c, -s], [s, c]]
        got = fr.tangent(moved, MATERIAL, **RULE)
        np.testing.assert_allclose(got, rot @ h @ rot.T, rtol=0, atol=1e-11 * np.abs(h).max())


def test_geometric_stiffness_without_stiffness_is_zero():
    curve = random_curve(1, 3, 0.3)
    g = fr.geometric_stiffness(curve, Material(mu=1.0))
    assert g.shape == (3 * curve.n_disks,) * 2 and not g.any()
    only_k = fr.assemble(curve, Material(mu=1.0)).K.toarray()
    np.testing.assert_array_equal(fr.tangent(curve, Material(mu=1.0)), only_k)


# -- load stiffness ---------------------------------------------------------------------------
@pytest.mark.parametrize(("degree", "ratio"), [(2, 0.6), (3, 0.1), (5, 0.6)])
def test_load_stiffness_is_complex_step_of_the_load_force(degree, ratio):
    curve = random_curve(50 + degree, degree, ratio)
    material = Material(mu=lambda u, v: 1.0 + 0.5 * np.cos(u) + 0.1 * v)

    def field(u, v):
        return np.stack([0.3 + u * v, -1.0 + 0.2 * v**2], axis=-1)

    for loads in (LOADS, {"force": field}, {"gravity": [1.0, -2.0]}):
        stiff = fr.load_stiffness(curve, loads, material, **RULE)
        want = _complex_jacobian(
            lambda d, loads=loads: fr.load_force(curve, loads, material, **RULE, disks=d), curve
        )
        scale = np.abs(stiff).max()
        assert scale > 0
        assert np.abs(stiff - want).max() <= 1e-12 * scale
        assert np.abs(stiff - stiff.T).max() <= 1e-14 * scale
        # J is homogeneous of degree 0 (dJ/dp p = 0) and does not see translations
        assert np.abs(stiff @ curve.p).max() <= 1e-12 * scale * np.abs(curve.p).max()
        for axis in (0, 1):
            t = np.zeros(curve.p.size)
            t[axis::3] = 1.0
            assert np.abs(stiff @ t).max() <= 1e-12 * scale
    # the residual's tangent: K + G - L
    h = fr.tangent(curve, material, **RULE, loads=LOADS)
    np.testing.assert_allclose(
        h,
        fr.tangent(curve, material, **RULE) - fr.load_stiffness(curve, LOADS, material, **RULE),
        rtol=0,
        atol=1e-14 * np.abs(h).max(),
    )


def test_load_force_is_the_distributed_force():
    """``load_force`` (``int J^T (f + mu g)``) against ``fr.distributed_force``."""
    curve = random_curve(5, 3, 0.4)
    mu = 2.5
    got = fr.load_force(curve, LOADS, Material(mu=mu))
    want = fr.distributed_force(curve, np.add(LOADS["force"], mu * np.array(LOADS["gravity"])))
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-13 * np.abs(want).max())


def test_load_input_errors():
    curve = random_curve(5, 3, 0.4)
    with pytest.raises(ValueError, match="unknown load"):
        fr.load_stiffness(curve, {"wind": [1.0, 0.0]})
    with pytest.raises(ValueError, match="material"):
        fr.load_stiffness(curve, {"gravity": [0.0, -1.0]})
    with pytest.raises(ValueError, match="shape"):
        fr.load_force(curve, {"force": [1.0, 0.0, 0.0]})
    with pytest.raises(TypeError, match="mapping"):
        fr.tangent(curve, MATERIAL, loads=[0.0, -1.0])
    assert not fr.load_stiffness(curve, {}).any()


# -- convergence ------------------------------------------------------------------------------
@pytest.mark.parametrize("ratio", [0.1, 0.6])
def test_default_tangent_quadrature_converged(ratio):
    """Default (order, refine) against (order + 4, refine + 1), like ``fr.convergence``."""
    curve = random_curve(11, 3, ratio)
    errors = fr.tangent_convergence(curve, MATERIAL, loads=LOADS)
    assert set(errors) == {"K", "G", "H", "L"}
    assert max(errors.values()) < 1e-8, errors


def test_tangent_order_study_decreases():
    """``G`` and ``H`` converge with the Gauss order at fixed refine, and with refine."""
    curve = DiskBSpline(FAT_CUBIC)
    ref = fr.tangent(curve, MATERIAL, order=20, refine=4)
    errors = []
    for order in (4, 8, 12):
        h = fr.tangent(curve, MATERIAL, order=order, refine=2)
        errors.append(np.linalg.norm(h - ref) / np.linalg.norm(ref))
    assert errors[0] > 10 * errors[1] > 100 * errors[2], errors
    assert errors[0] > 1e-6
    by_refine = [
        np.linalg.norm(fr.tangent(curve, MATERIAL, order=6, refine=r) - ref) for r in (0, 1, 2)
    ]
    assert by_refine[0] > by_refine[1] > by_refine[2], by_refine


# -- the figures of the fat cubic -------------------------------------------------------------
def _reduced_eigenvalues(stiffness, mass, n):
    """Eigenvalues ``omega^2`` of ``(A, M)`` with both end disks' x and y fixed."""
    fixed = {0, 1, 3 * (n - 1), 3 * (n - 1) + 1}
    free = [i for i in range(3 * n) if i not in fixed]
    return eigh(stiffness[np.ix_(free, free)], mass[np.ix_(free, free)], eigvals_only=True)


def test_fat_cubic_figures():
    """The figures quoted for the fat cubic at converged quadrature (Table 1 material):
    ``||G|| / ||K||`` and the lowest eigenvalues of ``(K, M)`` and ``(H, M)``, ends' x, y
    fixed. ``H`` is indefinite: the configuration is not an equilibrium of U (K p != 0), and
    the true Hessian has two descending directions that K alone does not show."""
    curve = DiskBSpline(FAT_CUBIC)
    asm = fr.assemble(curve, TABLE1)
    k, m = asm.K.toarray(), asm.M.toarray()
    g = fr.geometric_stiffness(curve, TABLE1)
    assert np.linalg.norm(g) / np.linalg.norm(k) == pytest.approx(0.3805053, rel=1e-6)
    lam_k = _reduced_eigenvalues(k, m, curve.n_disks)
    lam_h = _reduced_eigenvalues(k + g, m, curve.n_disks)
    np.testing.assert_allclose(lam_k[:3], [11.153264, 49.659666, 65.632464], rtol=1e-6)
    np.testing.assert_allclose(lam_h[:3], [-6.658420, -1.289759, 58.592350], rtol=1e-6)


# -- the engine at the same rule ----------------------------------------------------------------
@pytest.mark.parametrize("kernel", ["numpy", "numba"])
@pytest.mark.parametrize(("degree", "ratio"), [(3, 0.6), (5, 0.1), (2, 0.6)])
def test_engine_tangent_matches_the_reference_at_the_same_rule(degree, ratio, kernel):
    """The engine's ``Assembly(..., tangent=True).H`` and its residual tangent with gravity and
    a distributed force against this reference at the engine's q-point Gauss rule
    (``order = 2 q - 1, refine = 0, v_elements = 1``): round-off, which checks the code."""
    from ddbsc import Distributed, Gravity
    from ddbsc.assembly import Assembly, AssemblyPlan, Grid
    from ddbsc.dynamics.analysis import residual_tangent

    curve = random_curve(60 + degree, degree, ratio)
    material = Material(
        mu=lambda u, v: 1.3 + 0.2 * u**2 + 0.1 * v,
        gamma=0.4,
        alpha=(1.0, 2.0),
        beta=(0.1, 0.2, 0.3),
    )
    for q in (3, 5):
        rule = {"order": 2 * q - 1, "refine": 0, "v_elements": 1}
        plan = AssemblyPlan(curve, material, Grid.gauss(curve.knots, q, q), kernel=kernel)
        engine = Assembly(plan, curve.p, tangent=True).H.toarray()
        want = fr.tangent(curve, material, **rule)
        assert np.abs(engine - want).max() <= 1e-12 * np.abs(want).max()
        for force, loads in (
            (Gravity([0.2, -9.81]), {"gravity": [0.2, -9.81]}),
            (Distributed([0.3, -1.0]), {"force": [0.3, -1.0]}),
        ):
            got = residual_tangent(plan, curve.p, [force], curve, 0.0).tangent
            got = got.toarray() if hasattr(got, "toarray") else np.asarray(got)
            want = fr.tangent(curve, material, **rule, loads=loads)
            assert np.abs(got - want).max() <= 1e-12 * np.abs(want).max(), loads


# -- the rest-shape energy --------------------------------------------------------------------
REST_MATERIAL = Material(
    alpha=(lambda u, v: 2.0 + 0.5 * np.sin(u) + 0.1 * v**2, 0.7),
    beta=(0.3, lambda u, v: 0.4 + 0.1 * u**2, 0.0),
)


def _deformed(rest, seed: int, amount: float = 0.15) -> DiskBSpline:
    """``rest`` with every disk moved by up to ``amount`` (x, y) and its radius by 10 %."""
    rng = np.random.default_rng(seed)
    disks = rest.disks.copy()
    disks[:, :2] += amount * rng.uniform(-1, 1, disks[:, :2].shape)
    disks[:, 2] *= 1 + 0.1 * rng.uniform(-1, 1, rest.n_disks)
    return DiskBSpline(disks, rest.degree, rest.knots)


def _motions(curve):
    """Proper rigid motions of ``curve``: a translation, a random rotation, and exactly 90 and
    180 degrees (built by swapping and negating coordinates, no cos/sin)."""
    x, y, r = curve.disks.T
    exact = {"90": np.c_[-y, x, r], "180": np.c_[-x, -y, r]}
    out = {
        "identity": curve,
        "translation": DiskBSpline(curve.disks + [2.5, -1.0, 0.0], curve.degree, curve.knots),
    }
    out["rotation"] = _rotated(curve, 2.17, (0.5, 1.5))
    for key, disks in exact.items():
        out[key] = DiskBSpline(disks + [1.0, -0.5, 0.0], curve.degree, curve.knots)
    return out


def _rest_scale(rest, material) -> float:
    """The energy the quantities themselves would carry: E with a0, kappa0, r0, r0' set to 0."""
    q = fr.quadrature(rest)
    inv = fr.skeleton_invariants(rest, q.u)
    total = 0.0
    for density, key in fr.REST_TERMS:
        w = fr.density_values(material, density, rest, q.u, q.v)
        w = w * inv["a"] ** 4 if key == "kappa" else w
        total += float(np.sum(0.5 * w * inv[key] ** 2 * q.dx))
    return total


@pytest.mark.parametrize("degree", [2, 3, 4, 5])
def test_rest_energy_and_force_vanish_at_rigid_motions(degree):
    rest = random_curve(200 + degree, degree, 0.4)
    scale = _rest_scale(rest, REST_MATERIAL)
    hess = fr.rest_tangent(rest, rest, REST_MATERIAL)
    force_scale = np.linalg.norm(hess) * np.linalg.norm(rest.p)
    for name, moved in _motions(rest).items():
        energy = fr.rest_energy(moved, rest, REST_MATERIAL)
        force = fr.rest_force(moved, rest, REST_MATERIAL)
        assert 0.0 <= energy <= 1e-24 * scale, name  # quadratic in residuals of ~1e-12
        assert np.linalg.norm(force) <= 1e-12 * force_scale, name
    # a reflection is not a proper rigid motion: the signed curvature changes sign
    mirrored = DiskBSpline(rest.disks * [1.0, -1.0, 1.0], rest.degree, rest.knots)
    assert fr.rest_energy(mirrored, rest, REST_MATERIAL) > 1e-3 * scale


@pytest.mark.parametrize(("degree", "ratio"), CASES)
def test_rest_force_is_the_gradient_and_rest_tangent_its_jacobian(degree, ratio):
    rest = random_curve(300 + degree, degree, ratio)
    curve = _deformed(rest, degree)
    energy = fr.rest_energy(curve, rest, REST_MATERIAL, **RULE)
    force = fr.rest_force(curve, rest, REST_MATERIAL, **RULE)
    hess = fr.rest_tangent(curve, rest, REST_MATERIAL, **RULE)
    assert energy > 0
    grad = _complex_jacobian(
        lambda d: fr.rest_energy(curve, rest, REST_MATERIAL, **RULE, disks=d), curve
    )
    jac = _complex_jacobian(
        lambda d: fr.rest_force(curve, rest, REST_MATERIAL, **RULE, disks=d), curve
    )
    assert np.abs(grad - force).max() <= 1e-12 * np.abs(force).max()
    assert np.abs(jac - hess).max() <= 1e-12 * np.abs(hess).max()
    assert np.abs(hess - hess.T).max() <= 1e-13 * np.abs(hess).max()


def test_rest_energy_is_invariant_under_rigid_motions_of_the_current_curve():
    """E(R p + t; rest) = E(p; rest) for a deformed p: F(R p) = R F(p), H(R p) = R H R^T."""
    rest = random_curve(401, 4, 0.5)
    curve = _deformed(rest, 4)
    n = curve.n_disks
    energy = fr.rest_energy(curve, rest, REST_MATERIAL)
    force = fr.rest_force(curve, rest, REST_MATERIAL)
    hess = fr.rest_tangent(curve, rest, REST_MATERIAL)
    for name, moved in _motions(curve).items():
        angle = {"rotation": 2.17, "90": np.pi / 2, "180": np.pi}.get(name, 0.0)
        rot = np.eye(3 * n)
        c, s = np.cos(angle), np.sin(angle)
        for i in range(n):
            rot[3 * i : 3 * i + 2, 3 * i : 3 * i + 2] = [[c, -s], [s, c]]
        assert fr.rest_energy(moved, rest, REST_MATERIAL) == pytest.approx(energy, rel=1e-12)
        got = fr.rest_force(moved, rest, REST_MATERIAL)
        np.testing.assert_allclose(got, rot @ force, rtol=0, atol=1e-11 * np.abs(force).max())
        got = fr.rest_tangent(moved, rest, REST_MATERIAL)
        np.testing.assert_allclose(got, rot @ hess @ rot.T, rtol=0, atol=1e-11 * np.abs(hess).max())


def test_rest_tangent_at_rest_is_semidefinite_with_the_rigid_motions_as_null_space():
    rest = random_curve(402, 3, 0.5)
    n = rest.n_disks
    hess = fr.rest_tangent(rest, rest, REST_MATERIAL)
    eig = np.linalg.eigvalsh(hess)
    assert np.all(eig[:3] <= 1e-12 * eig[-1]) and eig[0] >= -1e-12 * eig[-1]
    assert eig[3] > 1e-6 * eig[-1]  # nothing else is free
    rigid = [
        np.tile([1.0, 0.0, 0.0], n),
        np.tile([0.0, 1.0, 0.0], n),
        _rotation_generator(n) @ rest.p,
    ]
    for mode in rigid:
        assert np.linalg.norm(hess @ mode) <= 1e-12 * np.linalg.norm(hess) * np.linalg.norm(mode)


def _arc_pair(degree: int, n: int, length: float, curvature: float, radius: float = 0.01):
    """A straight rest strand ``c0 = (L u, 0)`` (exact, Greville abscissae) and the same
    strand bent into the arc of ``curvature`` at unchanged length: the B-spline on the same
    knots interpolating ``(sin(k L u)/k, (1 - cos(k L u))/k)`` at the Greville abscissae."""
    from scipy.interpolate import make_interp_spline

    from ddbsc.geometry.bspline import clamped_uniform_knots

    knots = clamped_uniform_knots(n, degree)
    greville = np.array([knots[i + 1 : i + degree + 1].mean() for i in range(n)])
    rest = DiskBSpline(np.c_[length * greville, 0 * greville, np.full(n, radius)], degree, knots)
    phase = curvature * length * greville
    xy = np.c_[np.sin(phase), 1 - np.cos(phase)] / curvature
    spline = make_interp_spline(greville, xy, k=degree, t=knots)
    return rest, DiskBSpline(np.c_[spline.c, np.full(n, radius)], degree, knots)


def _independent_rest_energy(curve, rest, alpha11, beta11) -> float:
    """``int alpha11 (a - a0)^2 + beta11 a0^4 (kappa - kappa0)^2 du`` (constant densities,
    ``int dv = 2`` done) with scipy's BSpline derivatives and adaptive quadrature per span."""
    from scipy.integrate import quad
    from scipy.interpolate import BSpline

    def measures(c):
        spline = BSpline(np.asarray(c.knots), c.disks[:, :2], c.degree)
        return lambda u: (spline(u, nu=1), spline(u, nu=2))

    now, ref = measures(curve), measures(rest)

    def integrand(u):
        (d1, d2), (e1, e2) = now(u), ref(u)
        a, a0 = np.hypot(*d1), np.hypot(*e1)
        kappa = (d1[0] * d2[1] - d1[1] * d2[0]) / a**3
        kappa0 = (e1[0] * e2[1] - e1[1] * e2[0]) / a0**3
        return alpha11 * (a - a0) ** 2 + beta11 * a0**4 * (kappa - kappa0) ** 2

    breaks = np.unique(curve.knots)
    return sum(
        quad(integrand, lo, hi, epsabs=0, epsrel=1e-13, limit=200)[0]
        for lo, hi in zip(breaks[:-1], breaks[1:], strict=True)
    )


def test_bent_strand_energy_closed_form():
    """A straight strand of length L bent into an arc of curvature k at unchanged length:
    E = int beta11 a0^4 k^2 du = beta11 L^4 k^2. A B-spline can only approximate the arc, so
    the closed form holds to the interpolation error, which falls at about order 6.6 for
    quintics; the quadrature itself matches scipy's adaptive integration to 1e-12."""
    length, curvature, alpha11, beta11 = 2.0, 1.2, 5.0, 0.3
    material = Material(alpha=(alpha11, 1.0), beta=(beta11, 1.0, 0.0))
    exact = beta11 * length**4 * curvature**2
    errors = []
    for n in (12, 24, 48):
        rest, bent = _arc_pair(5, n, length, curvature)
        energy = fr.rest_energy(bent, rest, material)
        errors.append(abs(energy - exact) / exact)
    assert errors[-1] < 1e-10, errors
    rates = np.log2(np.array(errors[:-1]) / errors[1:])
    assert np.all(rates > 5.5), rates
    # the same integral with nothing of fem_reference: to quadrature accuracy
    rest, bent = _arc_pair(5, 12, length, curvature)
    independent = _independent_rest_energy(bent, rest, alpha11, beta11)
    assert fr.rest_energy(bent, rest, material) == pytest.approx(independent, rel=1e-12)


def test_rest_quadrature_converged():
    rest = random_curve(403, 3, 0.6)
    curve = _deformed(rest, 5, 0.4)
    for func in (fr.rest_energy, fr.rest_force, fr.rest_tangent):
        a = np.asarray(func(curve, rest, REST_MATERIAL))
        b = np.asarray(func(curve, rest, REST_MATERIAL, order=20, refine=4))
        assert np.linalg.norm(a - b) <= 1e-10 * np.linalg.norm(b), func.__name__


def test_rest_pair_must_share_the_basis():
    rest = random_curve(404, 3, 0.3)
    other = DiskBSpline(rest.disks, rest.degree)  # clamped uniform knots on [0, 1]
    with pytest.raises(ValueError, match="same degree"):
        fr.rest_energy(other, rest, REST_MATERIAL)


def test_skeleton_invariants_of_a_circle_arc():
    rest, bent = _arc_pair(5, 48, 2.0, 1.2, radius=0.05)
    u = np.linspace(0, 1, 11)
    inv = fr.skeleton_invariants(bent, u)
    np.testing.assert_allclose(inv["a"], 2.0, rtol=1e-8)
    np.testing.assert_allclose(inv["kappa"], 1.2, rtol=1e-7)
    np.testing.assert_allclose(inv["r"], 0.05, rtol=1e-14)
    np.testing.assert_allclose(inv["dr"], 0.0, atol=1e-13)
    mirrored = fr.skeleton_invariants(bent, u, disks=bent.disks * [1, -1, 1])
    np.testing.assert_allclose(mirrored["kappa"], -inv["kappa"], rtol=1e-14)


# -- rod densities -------------------------------------------------------------------------------
def _curved_rest() -> DiskBSpline:
    """A curved cubic with strongly non-uniform speed (a0 varies by a factor of about 3)."""
    return DiskBSpline(
        [[0, 0, 0.05], [0.3, 0.4, 0.05], [1.5, 1.0, 0.05], [3.5, 0.2, 0.05], [5, 1.5, 0.05]],
        knots=[0, 0, 0, 0, 0.2, 1, 1, 1, 1],
    )


def _length_and_bending(rest) -> tuple[float, float]:
    """``L = int a0 du`` and ``int kappa0^2 ds`` with scipy alone."""
    from scipy.integrate import quad
    from scipy.interpolate import BSpline

    spline = BSpline(np.asarray(rest.knots), rest.disks[:, :2], rest.degree)

    def a0(u):
        return np.hypot(*spline(u, nu=1))

    def k2ds(u):
        d1, d2 = spline(u, nu=1), spline(u, nu=2)
        return (d1[0] * d2[1] - d1[1] * d2[0]) ** 2 / np.hypot(*d1) ** 5

    breaks = np.unique(rest.knots)
    spans = list(zip(breaks[:-1], breaks[1:], strict=True))
    length = sum(quad(a0, lo, hi, epsabs=0, epsrel=1e-13)[0] for lo, hi in spans)
    bending = sum(quad(k2ds, lo, hi, epsabs=0, epsrel=1e-13)[0] for lo, hi in spans)
    return length, bending


def test_rod_densities_stretch_bend_and_kinetic_energy():
    """With rod_densities(rho_A, EA, EI, c):

    - scaling the rest curve by (1 + eps) gives a = (1 + eps) a0, kappa = kappa0 / (1 + eps),
      so E = EA/2 eps^2 L + EI/2 (eps / (1 + eps))^2 int kappa0^2 ds;
    - a rigid translation at velocity w has kinetic energy rho_A/2 |w|^2 L and Rayleigh
      function c/2 |w|^2 L;
    - a straight strand bent into an arc has E = EI/2 k^2 L (to interpolation accuracy).
    """
    rho_a, ea, ei, c = 1.7, 40.0, 0.8, 0.3
    rest = _curved_rest()
    rod = fr.rod_densities(rest, rho_a, ea, ei, damping=c)
    length, bending = _length_and_bending(rest)
    eps = 0.03
    scaled = DiskBSpline(rest.disks * [1 + eps, 1 + eps, 1.0], rest.degree, rest.knots)
    want = ea / 2 * eps**2 * length + ei / 2 * (eps / (1 + eps)) ** 2 * bending
    assert fr.rest_energy(scaled, rest, rod) == pytest.approx(want, rel=1e-10)
    asm = fr.assemble(rest, rod)
    w = np.array([0.6, -1.1])
    velocity = np.tile([*w, 0.0], rest.n_disks)
    kinetic = 0.5 * velocity @ (asm.M @ velocity)
    rayleigh = 0.5 * velocity @ (asm.D @ velocity)
    assert kinetic == pytest.approx(rho_a / 2 * (w @ w) * length, rel=1e-10)
    assert rayleigh == pytest.approx(c / 2 * (w @ w) * length, rel=1e-10)
    # bending of a straight strand, and callables of u for the properties
    rest, bent = _arc_pair(5, 48, 2.0, 1.2)
    rod = fr.rod_densities(rest, rho_a, lambda u: np.full_like(u, ea), lambda u: ei + 0 * u)
    assert fr.rest_energy(bent, rest, rod) == pytest.approx(ei / 2 * 1.2**2 * 2.0, rel=1e-9)
    assert rod.gamma == 0.0 and rod.alpha22 == 0.0 and rod.beta12 == 0.0 and rod.beta22 == 0.0


@pytest.mark.parametrize("module", [fr, fr.geometric, fr.rest])
def test_docstring_examples(module):
    import doctest

    result = doctest.testmod(module, optionflags=doctest.ELLIPSIS)
    assert result.attempted > 0 and result.failed == 0
