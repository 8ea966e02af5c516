"""Equilibrium shapes and vibration modes."""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

from ..assembly import Assembly, AssemblyPlan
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
    converges quadratically near the solution; a backtracking line search halves the step
    while it would lose the region or a radius, or not reduce the residual. It stops when
    the update is below ``tol`` relative to the size of the curve.

    ``rest`` (None, "initial" or a DiskBSpline) measures the elastic energy from a rest
    shape, as in :class:`~ddbsc.dynamics.simulation.Simulation`.

    Raises
    ------
    SimulationError
        If the iteration does not converge in ``max_iter`` iterations or cannot find a
        step that keeps the curve valid. Free radii under tension have no equilibrium with
        positive radius (``docs/math.md``, "Free radii contract"): fix them with
        ``ConstantRadii()``.
    """
    forces = tuple(forces)
    red = reduce(tuple(constraints), curve)
    plan = AssemblyPlan(curve, material, grid, rest=rest_curves(rest, (curve,)))
    validity = StateCheck(curve.knots, curve.degree)
    p = red.expand(red.project(curve.p))
    scale = max(np.ptp(curve.disks[:, :2], axis=0).max(), curve.disks[:, 2].max())
    lin = residual_tangent(plan, p, forces, curve, t)
    start = np.linalg.norm(red.reduce_vector(lin.residual))  # the scale of the residual
    history = []
    for iteration in range(1, int(max_iter) + 1):
        rq = red.reduce_vector(lin.residual)
        dp = red.expand_velocity(-solve(red.reduce_matrix(lin.tangent), rq))
        norm, step = np.linalg.norm(rq), 1.0
        for _ in range(30):  # backtracking: keep the curve valid, reduce the residual
            trial = p + step * dp
            problem = validity.problem(trial)
            if problem is None:
                found = residual_tangent(plan, trial, forces, curve, t)
                if np.linalg.norm(red.reduce_vector(found.residual)) <= (1 - 1e-4 * step) * norm:
                    break
                if np.abs(step * dp).max() <= tol * scale:  # at round-off: accept
                    break
            step *= 0.5
        else:
            raise SimulationError(
                f"static solve, iteration {iteration}: no step along Newton's direction keeps "
                f"the curve valid and lowers the residual (last: {problem or 'no decrease'}); "
                "try a smaller load, more rigidity, or ConstantRadii()"
            )
        p, lin = trial, found
        ref = max(np.linalg.norm(red.reduce_vector(lin.force)), start, np.finfo(float).tiny)
        relative = float(np.linalg.norm(red.reduce_vector(lin.residual)) / ref)
        history.append(relative)
        if np.abs(step * dp).max() <= tol * scale:
            return Equilibrium(
                DiskBSpline(p.reshape(-1, 3), curve.degree, curve.knots),
                iteration,
                relative,
                tuple(history),
            )
    raise SimulationError(
        f"static solve did not converge in {max_iter} Newton iterations (last relative "
        f"residual {history[-1]:.3g}); try a smaller load, more rigidity, or ConstantRadii()"
    )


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
