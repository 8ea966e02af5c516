"""Equilibrium shapes and vibration modes."""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from numbers import Integral

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from ..assembly import Assembly, AssemblyPlan
from ..assembly.defaults import resolve_grid
from ..errors import ParameterError, SimulationError
from ..geometry.curve import DiskBSpline
from ..geometry.validity import StateCheck
from ..material import Material
from .constraints import Constraint, reduce
from .forces import load_tangent, total_force
from .integrators import solve
from .rest import rest_curves


@dataclass(frozen=True)
class Equilibrium:
    """Result of :func:`static_solve`.

    Attributes
    ----------
    curve : DiskBSpline
        The equilibrium shape.
    iterations : int
        Newton iterations taken.
    residual : float
        ``|G^T (K(p) p - f(p))|`` at the end, relative to the larger of ``|G^T f(p)|`` and
        the residual at the start.
    history : tuple of float
        The relative residual after every iteration (quadratic convergence shows here).
    """

    curve: DiskBSpline
    iterations: int
    residual: float
    history: tuple[float, ...] = ()


def residual_tangent(plan: AssemblyPlan, p: np.ndarray, forces, curve, t: float):
    """The residual ``R(p) = K(p) p - f(p)`` and its exact tangent ``dR/dp``.

    Returns
    -------
    Linearisation
        ``asm`` (assembled at p with ``tangent=True``), ``force`` ``f(p)`` and
        ``residual`` (S 3N,), and ``tangent`` ``H - df/dp`` (sparse, or dense when a force
        adds a dense part: a point or follower load).
    """
    loads = load_tangent(forces, plan, p, t)
    asm = Assembly(plan, p, tangent=True, loads=loads.field)
    trusted = DiskBSpline.construct_fast(p.reshape(-1, 3), curve.degree, curve.knots)
    f = total_force(forces, trusted, asm, t)
    tangent = asm.H if loads.matrix is None else asm.H.toarray() + loads.matrix
    elastic = asm.H @ p if plan.rest is None else asm.elastic_force  # H p = K p (Euler)
    return Linearisation(asm, f, elastic - f, tangent)


@dataclass(frozen=True)
class Linearisation:
    """What :func:`residual_tangent` returns (see there)."""

    asm: Assembly
    force: np.ndarray
    residual: np.ndarray
    tangent: object


#: Continuation: the largest relative change of a control-polygon edge's length a load
#: step's first Newton step (its predictor) may make; beyond it the step is shortened.
STRETCH_LIMIT = 0.25
#: Continuation: Newton steps a load step's corrector may take, and the contraction
#: ``|dq_k| / |dq_(k-1)|`` it must keep, before the load step is shortened.
CORRECTOR_STEPS = 8
CONTRACTION = 0.5
#: Continuation: an intermediate load step's corrector stops at this update relative to
#: the curve's size.
MIDWAY_TOL = 3e-3


def static_solve(
    curve: DiskBSpline,
    material: Material,
    *,
    constraints: Iterable[Constraint] = (),
    forces: Iterable = (),
    grid=None,
    t: float = 0.0,
    tol: float = 1e-10,
    max_iter: int = 30,
    rest=None,
) -> Equilibrium:
    """Shape where ``K(p) p = f(p)`` under the constraints, by Newton's method.

    Each iteration solves ``G^T T G dq = -G^T R`` with the exact tangent
    ``T = d(K(p) p - f(p))/dp`` (:func:`residual_tangent`: the geometric stiffness of the
    elastic force and the stiffness of configuration-dependent loads included), so it
    converges quadratically near the solution. It stops when the update is below ``tol``
    relative to the size of the curve.

    With a rest shape the stretch term's axial force is carried as an unknown of its own
    (the mixed integration-point Newton method, :class:`_AxialForce`): after a step the
    tangent's geometric part takes the axial force linearised along that step, not the one
    of the trial shape, where a stiff rod that has turned is stretched to second order in
    the turn. The residual and the solution are unchanged; on a clamped cantilever with
    EA L^2 / EI = 1e6 under tip loads and its own weight up to P L^2 / EI = q L^3 / EI =
    10, 4 to 48 disks, degrees 2 to 4, every case converges in at most 26 iterations
    (``tests/dynamics/test_static_grid.py``).

    When Newton from the start does not converge (a large deflection from the rest shape,
    where the first step would stretch a stiff rod far out of shape), the load is raised
    in steps: the solve follows ``H(p, lam) = R(p) - (1 - lam) R(p0)`` from the start
    ``p0`` (``lam = 0``) to the equilibrium (``lam = 1``; for dead loads from an unloaded
    rest shape, ``lam`` is the load factor). A load step's first Newton step, from the
    last equilibrium, is the tangent predictor; it may change no control-polygon edge's
    length by more than :data:`STRETCH_LIMIT`; its corrector must contract (each update at
    most :data:`CONTRACTION` of the last) and converge in :data:`CORRECTOR_STEPS` steps,
    else the load step is shortened (to a fraction of the step tried); it is lengthened
    after a quick convergence. The
    first load step is the whole load: a problem Newton solves from the start is solved
    as before. ``iterations`` counts every Newton step, those of shortened load steps too.

    ``rest`` (None, "initial" or a DiskBSpline) measures the elastic energy from a rest
    shape, as in :class:`~ddbsc.dynamics.simulation.Simulation`.

    Raises
    ------
    ParameterError
        If ``max_iter`` is not a positive integer.
    SimulationError
        If the iteration does not converge in ``max_iter`` iterations or cannot find a
        step that keeps the curve valid. Free radii under tension have no equilibrium with
        positive radius (``docs/math.md``, "Free radii contract"): fix them with
        ``ConstantRadii()``.
    """
    if isinstance(max_iter, bool) or not (isinstance(max_iter, Integral) and max_iter >= 1):
        raise ParameterError(f"max_iter must be a positive integer, got {max_iter!r:.40}")
    forces = tuple(forces)
    red = reduce(tuple(constraints), curve)
    grid = resolve_grid(curve, grid, material)
    plan = AssemblyPlan(curve, material, grid, rest=rest_curves(rest, (curve,)))
    validity = StateCheck(curve.knots, curve.degree)
    p = red.expand(red.project(curve.p))
    scale = max(np.ptp(curve.disks[:, :2], axis=0).max(), curve.disks[:, 2].max())

    axial = None if plan.rest is None else _AxialForce(plan)

    def linearise(q, force=None):
        """Residual and factored tangent at q; with ``force``, the stretch term's axial
        force in the tangent's geometric part (see :class:`_AxialForce`)."""
        lin = residual_tangent(plan, q, forces, curve, t)
        tangent = lin.tangent
        if force is not None:
            extra = axial.tangent_change(q, force)
            tangent = (
                tangent + extra.toarray() if isinstance(tangent, np.ndarray) else tangent + extra
            )
        return lin, red.reduce_vector(lin.residual), _Factor(red.reduce_matrix(tangent))

    def stretch(a, b):
        """Largest relative change of a control-polygon edge's length from a to b."""
        la = np.hypot(*np.diff(a.reshape(-1, 3)[:, :2], axis=0).T)
        lb = np.hypot(*np.diff(b.reshape(-1, 3)[:, :2], axis=0).T)
        return float(np.max(np.abs(lb - la) / np.maximum(la, 1e-12 * scale), initial=0.0))

    base = linearise(p)  # the last equilibrium of H (lam = 0: the start)
    r0 = base[1].copy()  # H(p, lam) = R(p) - (1 - lam) R(p0)
    start = np.linalg.norm(r0)  # the scale of the residual
    lam, dlam, history, iteration = 0.0, 1.0, [], 0
    base_p = p
    while True:
        target = min(1.0, lam + dlam)
        final = target >= 1.0
        ctol = tol * scale if final else max(MIDWAY_TOL, tol) * scale
        p, (lin, rq, factor), sizes, failed = base_p, base, [], None
        for k in range(CORRECTOR_STEPS if lam > 0 or not final else int(max_iter)):
            rhs = rq - (1.0 - target) * r0  # H(p, target)
            dp = red.expand_velocity(-factor.solve(rhs))
            trial, size = p + dp, np.abs(dp).max()
            if k == 0:
                pulled = stretch(p, trial)
            problem = validity.problem(trial)
            if problem is None:  # a step that lowers the residual is always taken
                found = linearise(trial, None if axial is None else axial.extrapolate(p, dp))
                lower = np.linalg.norm(found[1] - (1.0 - target) * r0) <= (1 - 1e-4) * (
                    np.linalg.norm(rhs)
                )
                if lower or size <= ctol:
                    pass
                elif k == 0 and pulled > STRETCH_LIMIT:
                    problem = f"the step stretches an edge by {pulled:.3g}"
                elif k > 0 and size > CONTRACTION * max(sizes[-2:]):
                    problem = "no contraction"
            if problem is not None:
                failed = problem
                break
            if iteration >= max_iter:
                raise SimulationError(
                    f"static solve did not converge in {max_iter} Newton iterations (last "
                    f"relative residual {history[-1]:.3g}); try a smaller load, more "
                    "rigidity, or ConstantRadii()"
                )
            iteration += 1
            p, (lin, rq, factor) = trial, found
            sizes.append(size)
            ref = max(np.linalg.norm(red.reduce_vector(lin.force)), start, np.finfo(float).tiny)
            history.append(float(np.linalg.norm(rq) / ref))
            if size <= ctol:
                break
        else:
            failed = "no convergence"
        if failed is None and final:
            return Equilibrium(
                DiskBSpline(p.reshape(-1, 3), curve.degree, curve.knots),
                iteration,
                history[-1],
                tuple(history),
            )
        if failed is None:  # the next load step: as long as the predictor's stretch allows
            lam, base_p, base = target, p, (lin, rq, factor)
            grow = 0.8 * (STRETCH_LIMIT / max(pulled, 1e-300)) ** 0.5
            dlam *= float(np.clip(grow, 0.5, 4.0)) * (0.5 if k >= 5 else 1.0)
        elif k == 0 and failed.startswith("the step stretches"):  # shorter than tried
            dlam = (target - lam) * float(np.clip(0.8 * (STRETCH_LIMIT / pulled) ** 0.5, 0.05, 0.5))
        else:
            dlam = 0.5 * (target - lam)
        if dlam < 1e-6:
            raise SimulationError(
                f"static solve, iteration {iteration}: no step along Newton's direction "
                f"keeps the curve valid and lowers the residual (last: {failed}); try a "
                "smaller load, more rigidity, or ConstantRadii()"
            )


class _AxialForce:
    """The axial force of a rest-shape energy's stretch term, carried through Newton steps.

    The stretch term ``w/2 (a - a0)^2`` (``a = |c'|`` at a u-point, ``w`` its weighted
    density ``alpha11``) has the Hessian ``w T T^T + n (I - T T^T) / a`` in ``c'``, with
    the axial force ``n = w (a - a0)``. A Newton step that turns a nearly inextensible rod
    stretches it to second order in the turn, and ``w (a - a0)`` at the trial shape is then
    a large force that the rod does not carry at the solution; in the geometric part
    ``n (I - T T^T) / a`` of the next tangent it stiffens or softens the bending directions
    by that much. The mixed integration-point Newton method (Magisano, Leonetti and
    Garcea, Int. J. Numer. Meth. Eng. 109, 2017) treats ``n`` at each u-point as an unknown
    of its own, eliminated point by point: the next tangent takes ``n`` linearised along the
    step, ``w (a - a0 + T . dc')`` at the last shape, instead. The residual, and so the
    solution, are those of the energy; only the path of the iteration changes, and it
    still converges quadratically (it is Newton's method on the mixed equations).
    """

    def __init__(self, plan: AssemblyPlan):
        self.plan = plan
        self.weight = plan.rest.weights[0]  # (nu,), the stretch term's density
        self.rest_speed = plan.rest.values[0, :, 0]
        self.b1 = plan.ders[:, 1]  # (nu, k + 1), the basis' u-derivatives
        k1 = plan.degree + 1
        disks = plan.first[:, None] + np.arange(k1)  # (nu, k + 1)
        index = 3 * disks[:, :, None] + np.arange(2)  # x, y of each active disk
        shape = (disks.shape[0], k1, 2, k1, 2)
        self.rows = np.broadcast_to(index[:, :, :, None, None], shape).ravel()
        self.cols = np.broadcast_to(index[:, None, None], shape).ravel()

    def _speed(self, p: np.ndarray) -> np.ndarray:
        """``c'`` at the u-points, shape (nu, 2)."""
        return self.plan.backend.derivatives(p, 1)[0, :, 1, :2]

    def extrapolate(self, p: np.ndarray, dp: np.ndarray) -> np.ndarray:
        """The axial force at the u-points linearised at ``p`` along the step ``dp``."""
        d = self._speed(p)
        a = np.hypot(d[:, 0], d[:, 1])
        along = np.einsum("ij,ij->i", d, self._speed(dp)) / a
        return self.weight * (a - self.rest_speed + along)

    def tangent_change(self, p: np.ndarray, force: np.ndarray) -> sp.csr_array:
        """What the tangent at ``p`` gains (3N, 3N) when the axial force is ``force``
        instead of ``w (a - a0)``: ``sum B^T (force - n) (I - T T^T) / a B``."""
        d = self._speed(p)
        a = np.hypot(d[:, 0], d[:, 1])
        t = d / a[:, None]
        g = (force - self.weight * (a - self.rest_speed)) / a
        proj = np.eye(2) - t[:, :, None] * t[:, None, :]  # (nu, 2, 2)
        local = np.einsum("i,ij,iJ,icD->ijcJD", g, self.b1, self.b1, proj)
        n = 3 * self.plan.n_disks
        return sp.csr_array(sp.coo_array((local.ravel(), (self.rows, self.cols)), shape=(n, n)))


class _Factor:
    """A sparse LU of a reduced tangent, solved for several right-hand sides
    (:func:`~ddbsc.dynamics.integrators.solve`'s errors)."""

    def __init__(self, matrix):
        self.matrix = matrix
        self._lu = None

    def solve(self, b: np.ndarray) -> np.ndarray:
        if self._lu is None:
            try:
                self._lu = spla.splu(sp.csc_matrix(self.matrix))
            except RuntimeError:
                return solve(self.matrix, b)  # raises its SimulationError
        return self._lu.solve(b)


@dataclass(frozen=True)
class Modes:
    """Result of :func:`modes`.

    Attributes
    ----------
    frequencies : ndarray, shape (k,)
        Angular frequencies ``omega`` (rad per unit time), ascending.
    shapes : ndarray, shape (3N, k)
        Mode shapes in full coordinates, M-orthonormal (``shapes.T @ M @ shapes = I``; for a
        non-symmetric tangent, normalised to ``phi^T M phi = 1`` each).
    growth : ndarray, shape (k,)
        ``Im(omega)`` of each mode: 0 for a conservative system; with a follower load a
        pair with growth ``< 0`` grows in time (flutter).
    """

    frequencies: np.ndarray
    shapes: np.ndarray
    growth: np.ndarray | None = None


def modes(
    curve: DiskBSpline,
    material: Material,
    *,
    constraints: Iterable[Constraint] = (),
    forces: Iterable = (),
    grid=None,
    count: int | None = None,
    t: float = 0.0,
    tangent: bool = True,
    rest=None,
) -> Modes:
    """Small vibrations about the shape ``curve``: ``(G^T T G) phi = omega^2 (G^T M G) phi``.

    The linearisation of eq. (19) about ``p0`` (the curve's coordinates), at rest: with
    ``p = p0 + e``, ``M(p0) e'' + T(p0) e = 0`` to first order in e, where ``T`` is the exact
    tangent ``d(K(p) p - f(p))/dp`` (:func:`residual_tangent`: ``K`` plus the geometric
    stiffness from the second derivatives of s in p, plus the stiffness of the loads in
    ``forces``). The damping is left out (undamped modes); the inertia term ``I p'`` is
    quadratic in ``e'`` and drops out. ``p0`` should be an equilibrium of ``forces`` (see
    :func:`static_solve`): elsewhere the curve also drifts, and the frequencies describe only
    the linearised force.

    A follower load (:class:`~ddbsc.dynamics.forces.NormalLoad`) makes ``T`` not symmetric:
    then the general eigenproblem is solved, ``frequencies`` holds ``Re(omega)`` and
    ``growth`` ``Im(omega)`` (a non-conservative load can make a pair of modes flutter).

    Parameters
    ----------
    forces : iterable of force objects
        Loads acting at ``p0`` (for their stiffness).
    count : int, optional
        Number of lowest modes returned (default all).
    tangent : bool, default True
        False linearises with ``K`` held at the current shape instead of the tangent (the
        engine's modes before the tangent existed; exact only where s is linear in p).
    rest : None, "initial" or DiskBSpline
        A rest shape for the elastic energy (see :class:`~ddbsc.dynamics.simulation.Simulation`);
        about the rest shape itself (``rest="initial"``) the modes are the rod's.
    """
    red = reduce(tuple(constraints), curve)
    grid = resolve_grid(curve, grid, material)
    plan = AssemblyPlan(curve, material, grid, rest=rest_curves(rest, (curve,)))
    forces = tuple(forces)
    if count is not None and not (isinstance(count, int | np.integer) and count >= 1):
        raise ParameterError(f"count must be a positive integer or None, got {count!r}")
    if tangent:
        lin = residual_tangent(plan, curve.p, forces, curve, t)
        asm, stiffness = lin.asm, lin.tangent
    else:
        asm = Assembly(plan, curve.p)
        stiffness = asm.K if plan.rest is None else asm.H
    kq = np.asarray(red.reduce_matrix(stiffness).toarray())
    mq = red.reduce_matrix(asm.M).toarray()
    n = kq.shape[0]
    k = n if count is None else min(int(count), n)
    try:
        np.linalg.cholesky(mq)
    except np.linalg.LinAlgError:
        raise SimulationError(
            "modes: the reduced mass matrix is singular or not positive definite (is the mass "
            "density zero somewhere, or do the constraints leave a coordinate no mass moves?)"
        ) from None
    if np.abs(kq - kq.T).max() <= 1e-12 * max(np.abs(kq).max(), 1e-300):
        lam, phi = sla.eigh(0.5 * (kq + kq.T), mq, subset_by_index=(0, k - 1))
        omega = np.sqrt(np.clip(lam, 0.0, None))
        return Modes(omega, red.G @ phi, np.zeros(k))
    lam, phi = sla.eig(kq, mq)
    omega = np.sqrt(lam.astype(complex))
    order = np.argsort(omega.real)[:k]
    omega, phi = omega[order], phi[:, order].real
    phi /= np.sqrt(np.einsum("ik,ij,jk->k", phi, mq, phi))
    return Modes(omega.real, red.G @ phi, omega.imag)
