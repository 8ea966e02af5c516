"""Equilibrium shapes and vibration modes."""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

from ..assembly import Assembly, AssemblyPlan
from ..errors import SimulationError
from ..geometry.curve import DiskBSpline
from ..geometry.validity import StateCheck
from ..material import Material
from .constraints import Constraint, reduce
from .forces import total_force
from .integrators import solve


@dataclass(frozen=True)
class Equilibrium:
    """Result of :func:`static_solve`.

    Attributes
    ----------
    curve : DiskBSpline
        The equilibrium shape.
    iterations : int
    residual : float
        Relative residual ``|G^T (K(p) p - f(p))| / |G^T f(p)|`` at the end.
    """

    curve: DiskBSpline
    iterations: int
    residual: float


def static_solve(
    curve: DiskBSpline,
    material: Material,
    *,
    constraints: Iterable[Constraint] = (),
    forces: Iterable = (),
    grid=None,
    t: float = 0.0,
    tol: float = 1e-10,
    max_iter: int = 100,
) -> Equilibrium:
    """Shape where ``K(p) p = f(p)`` under the constraints.

    Because K and f depend on p (through the tangent and the radii), the equation is solved
    by fixed-point iteration: ``G^T K(p_k) G q_{k+1} = G^T (f(p_k) - K(p_k) q0)``. Each
    iterate is a linear solve; the iteration stops when the update is below ``tol``
    relative to the size of the curve.

    Raises
    ------
    SimulationError
        If an iterate loses the region or a radius, or the iteration does not converge.
        Free radii under tension have no equilibrium with positive radius (docs/math.md,
        "Free radii contract"): fix them with ``ConstantRadii()``.
    """
    forces = tuple(forces)
    red = reduce(tuple(constraints), curve)
    plan = AssemblyPlan(curve, material, grid)
    validity = StateCheck(curve.knots, curve.degree)
    p = red.expand(red.project(curve.p))
    scale = max(np.ptp(curve.disks[:, :2], axis=0).max(), curve.disks[:, 2].max())
    for iteration in range(1, max_iter + 1):
        asm, f = _assemble(plan, p, curve, forces, t)
        rhs = red.reduce_vector(f - asm.K @ red.q0)
        p_new = red.expand(solve(red.reduce_matrix(asm.K), rhs))
        _check(validity, p_new, iteration)
        step = np.abs(p_new - p).max()
        p = p_new
        if step <= tol * scale:
            asm, f = _assemble(plan, p, curve, forces, t)
            res = np.linalg.norm(red.reduce_vector(asm.K @ p - f))
            ref = max(np.linalg.norm(red.reduce_vector(f)), np.finfo(float).tiny)
            return Equilibrium(
                DiskBSpline(p.reshape(-1, 3), curve.degree, curve.knots),
                iteration,
                float(res / ref),
            )
    raise SimulationError(
        f"static solve did not converge in {max_iter} iterations (last update {step:.3g}); "
        "try a smaller load, more rigidity, or ConstantRadii()"
    )


def _assemble(plan: AssemblyPlan, p, curve, forces, t):
    asm = Assembly(plan, p)
    trusted = DiskBSpline.construct_fast(p.reshape(-1, 3), curve.degree, curve.knots)
    return asm, total_force(forces, trusted, asm, t)


def _check(validity: StateCheck, p: np.ndarray, iteration: int) -> None:
    problem = validity.problem(p)
    if problem is None:
        return
    hint = "; free radii shrink under tension, use ConstantRadii()" if "radius" in problem else ""
    raise SimulationError(f"static solve, iteration {iteration}: {problem}{hint}")


@dataclass(frozen=True)
class Modes:
    """Result of :func:`modes`.

    Attributes
    ----------
    frequencies : ndarray, shape (k,)
        Angular frequencies ``omega`` (rad per unit time), ascending.
    shapes : ndarray, shape (3N, k)
        Mode shapes in full coordinates, M-orthonormal (``shapes.T @ M @ shapes = I``).
    """

    frequencies: np.ndarray
    shapes: np.ndarray


def modes(
    curve: DiskBSpline,
    material: Material,
    *,
    constraints: Iterable[Constraint] = (),
    grid=None,
    count: int | None = None,
) -> Modes:
    """Small vibrations about the current shape: ``K_q phi = omega^2 M_q phi``.

    The reduced matrices ``G^T K G`` and ``G^T M G`` of the constrained system are used,
    as for the linearisation of eq. (20) at rest (``K`` held at the current shape).

    Parameters
    ----------
    count : int, optional
        Number of lowest modes returned (default all).
    """
    red = reduce(tuple(constraints), curve)
    asm = Assembly(AssemblyPlan(curve, material, grid), curve.p)
    kq = red.reduce_matrix(asm.K).toarray()
    mq = red.reduce_matrix(asm.M).toarray()
    n = kq.shape[0]
    subset = None if count is None else (0, min(count, n) - 1)
    lam, phi = sla.eigh(kq, mq, subset_by_index=subset)
    omega = np.sqrt(np.clip(lam, 0.0, None))
    return Modes(omega, red.G @ phi)
