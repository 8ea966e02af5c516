"""Generalized-alpha (Bossak): Newton iterations on the exact tangent.

The coefficients and the algebra are :mod:`ddbsc.dynamics.alpha`'s; the Newton loop is here.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from ...assembly import Assembly
from ...batched import BlockDiagonal, inner
from ...errors import SimulationError
from ..integrators import solve

#: A Newton correction larger than this fraction of the last one (from the third
#: iteration on) switches the step's remaining corrections to the whole Jacobian. At 0.1
#: the swinging benchmark strands (100, rest shape, steps 100-200) switched often and took
#: 35 ms a step; at 0.5, 18 ms, with the same 4.2 iterations a step: there the fast
#: Jacobian still converges, and the stiff transient's whip still gets through.
EXACT_CONTRACTION = 0.5
#: The relative size of the directional differences of the whole Jacobian.
EXACT_STEP = 1e-7
#: GMRES of the whole Jacobian: relative residual and largest Krylov space.
EXACT_RTOL, EXACT_KRYLOV = 1e-6, 40


class NewtonFailure(SimulationError):
    """An alpha step Newton's method did not solve (a plain step is retried in halves)."""


def driven_rates(driven, t: float, v: np.ndarray, a: np.ndarray | None = None) -> None:
    """Set the velocity (and acceleration) of driven coordinates to their path's at time t,
    in place. The Newmark relations would otherwise turn the prescribed positions into
    accelerations that ring without decay at ``rho_inf = 1``."""
    for cols, values in driven:
        v[cols] = values(t, 1)
        if a is not None:
            a[cols] = values(t, 2)


class GeneralizedAlpha:
    """The generalized-alpha scheme with the coefficients ``sim._alpha``
    (:class:`~ddbsc.dynamics.alpha.AlphaParameters`)."""

    name = "alpha"

    def inertial_force(self, sim, p, p0, v0, a0, t, red) -> np.ndarray:
        """``M(p) ((1 - am) a+ + am a) + D(p) v+ + I(p, v+) v+`` of the alpha step at ``p``
        (``a+, v+`` from p by Newmark): the part of the residual whose derivative the fast
        Jacobian keeps only as ``(1 - am)/(beta dt^2) M + gamma/(beta dt) D``."""
        par, dt = sim._alpha, sim.dt
        a = par.acceleration(p, p0, v0, a0, dt)
        v = par.velocity(a, v0, a0, dt)
        driven_rates(red.driven, t, v, a)
        am = par.alpha_m
        return sim.plan.inertial_force(p, (1 - am) * a + am * a0, v)

    def exact_correction(self, sim, red, jacobian, tangent, p, p0, v0, a0, t, residual):
        """Newton's correction on the whole derivative of the alpha residual (reduced).

        ``J w = T w + (h(p + e w) - h(p)) / e``, ``h`` the inertial part
        (:meth:`inertial_force`): the derivatives of ``M(p) a``,
        ``D(p) v`` and ``I(p, v) v`` in p and, through ``v+``, in the velocity, as
        directional differences (one assembly each), solved by GMRES preconditioned with
        the fast Jacobian (``jacobian``). Used only where Newton stalls.
        """
        reduced = red.reduce_matrix(jacobian)
        if isinstance(reduced, BlockDiagonal):
            precondition = reduced.solve
        else:
            precondition = spla.splu(sp.csc_matrix(reduced)).solve
        size = reduced.shape[0]
        p_size = max(float(np.abs(p).max()), 1.0)
        inertial = self.inertial_force(sim, p, p0, v0, a0, t, red)

        def apply(x):
            w = red.expand_velocity(np.asarray(x).ravel())
            norm = float(np.abs(w).max())
            if norm == 0.0:
                return np.zeros(size)
            e = EXACT_STEP * p_size / norm
            dh = (self.inertial_force(sim, p + e * w, p0, v0, a0, t, red) - inertial) / e
            return red.reduce_vector(tangent @ w + dh)

        op = spla.LinearOperator((size, size), matvec=apply, dtype=float)
        pre = spla.LinearOperator((size, size), matvec=precondition, dtype=float)
        b = -red.reduce_vector(residual)
        dq, _ = spla.gmres(
            op,
            b,
            x0=precondition(b),
            M=pre,
            rtol=EXACT_RTOL,
            atol=0.0,
            restart=EXACT_KRYLOV,
            maxiter=1,
        )
        return dq

    def step(self, sim):
        """One generalized-alpha step (see :mod:`ddbsc.dynamics.alpha`).

        ``sim._asm`` is assembled at the linearisation point ``sim._q`` (the last Newton
        iterate of the previous step, next to its accepted state ``sim._p``, or with a rest
        shape that state itself): the first iteration solves the equations linearised there.

        The paper's energy: every later iterate is assembled once; a correction below
        ``newton_tol`` of the step's motion is applied without assembling again (its
        linearisation error is second order in the correction).

        With a rest shape the iterates need no matrices: the residual is evaluated exactly
        at each from the point coefficients (:meth:`Assembly.inertial_force`, the rest-shape
        force, the loads), and the Jacobian takes the rest-shape tangent there with M, D
        and the loads' stiffness of the step's start. Newton's iterates go as with every
        matrix at the iterate (measured on the benchmark strands: the same corrections to
        two digits, 5.0 iterations a step against 5.05, in their fast-swinging phase), each
        at a third of an assembly's cost; the state reached is assembled once, for its
        energies and as the next step's linearisation point.
        """
        s, dt, par = sim.state, sim.dt, sim._alpha
        step, t = s.step + 1, s.time + dt
        red = sim.step_reduction
        p0, v0, a0 = sim._p, s.velocity, sim._a
        q, asm, tangent = sim._q, sim._asm, sim._tangent
        _, f = sim._forces(asm, q, t)  # the loads at t+, at the linearisation point
        mats = sim._matrices(asm, f)
        matrix_free = sim.plan.rest is not None
        if matrix_free:  # the loads' stiffness (the tangent's part besides the rest shape's)
            loads = tangent - sim._rest_matrix(asm.rest_tangent)
            fixed_part = par.jacobian(mats.M, mats.D, loads, dt)  # the Jacobian but the rest's
        # Predictor: constant velocity. The acceleration of an unbalanced start holds the
        # stiff modes' full force; extrapolating with it overshoots far. (The first
        # iterate is the linear model's solution, whatever the predictor.)
        p = p0 + dt * v0
        for cols, values in red.driven:  # driven coordinates where the path has them
            p[cols] = values(t)
        scale = max(float(np.abs(p0).max()), 1e-300)
        previous, exact = np.inf, False
        at_iterate = None  # at an iterate: its Assembly without matrices, loads, rest tangent
        am = par.alpha_m
        for iteration in range(sim.max_newton + 1):
            a = par.acceleration(p, p0, v0, a0, dt)
            v = par.velocity(a, v0, a0, dt)
            driven_rates(red.driven, t, v, a)
            if at_iterate is None:  # the equations linearised at q
                elastic = asm.elastic_force - f + tangent @ (p - q)  # K p - f
                inertia = asm.inertia(v)
                residual = par.residual(mats.M, mats.D, elastic, 0.0, inertia, a, a0, v)
                jacobian = par.jacobian(mats.M, mats.D, tangent, dt)
            else:  # exactly at the iterate, without matrices
                at, f_at, rest = at_iterate
                residual = at.inertial_force((1.0 - am) * a + am * a0, v) + at.elastic_force - f_at
                jacobian = fixed_part + rest
            try:
                if exact:  # Newton stalled: the inertial terms' derivatives too (GMRES)
                    if at_iterate is not None:  # the tangent of F - f at the iterate
                        tangent = loads + at_iterate[2]
                    dq = self.exact_correction(
                        sim, red, jacobian, tangent, p, p0, v0, a0, t, residual
                    )
                else:
                    dq = solve(red.reduce_matrix(jacobian), -red.reduce_vector(residual))
            except SimulationError as exc:
                raise SimulationError(
                    f"simulation failed at step {step} (t = {t:.6g}): {exc}", step=step, time=t
                ) from None
            dp = red.expand_velocity(dq)
            p = p + dp
            motion = max(float(np.abs(p - p0).max()), 1e-14 * scale)
            size = float(np.abs(dp).max())
            # the error left after this correction, from the contraction seen so far
            left = size * min(1.0, size / previous) if previous > 0 else size
            # a slow contraction: the left-out derivatives of M, D and I matter (a fast
            # whip); from here on this step's corrections include them
            exact = exact or (iteration >= 2 and size > EXACT_CONTRACTION * previous)
            previous = size
            if iteration > 0 and (left <= sim.newton_tol * motion or size <= 1e-10 * scale):
                break
            if iteration == sim.max_newton:
                error = sim._fail(
                    step,
                    t,
                    f"Newton's method did not converge in {sim.max_newton} iterations (last "
                    f"correction {size:.3g}, {size / motion:.2g} of the step's motion)",
                )
                raise NewtonFailure(str(error), step=step, time=t)
            sim._check(p, step, t)
            sim.newton_iterations += 1
            if matrix_free:
                at = Assembly(sim.plan, p, matrices=False)
                at_iterate = (at, sim._forces(at, p, t)[1], sim._rest_matrix(at.rest_tangent))
            else:
                q = p
                asm, f, tangent = sim._assemble_tangent(q, t)
                mats = sim._matrices(asm, f)
        sim._check(p, step, t)
        a = par.acceleration(p, p0, v0, a0, dt)
        v = par.velocity(a, v0, a0, dt)
        driven_rates(red.driven, t, v, a)
        if matrix_free:  # the state reached: its energies, and the next linearisation point
            q = p
            asm, f, tangent = sim._assemble_tangent(q, t)
            mats = sim._matrices(asm, f)
        d = p - q  # the last correction: energies from the quadratic model about q
        force_q = asm.elastic_force
        potential = asm.potential_energy() + inner(force_q, d) + 0.5 * inner(d, tangent @ d)
        energies = asm.kinetic_energy(v), potential
        if not (math.isfinite(energies[0]) and math.isfinite(energies[1])):
            raise sim._fail(step, t, "non-finite energy")
        f_old = sim._f
        dp = p - p0
        dissipated = s.dissipated + inner(dp, mats.D @ dp) / dt
        work = s.work + 0.5 * inner(f_old + f, dp) + sim._driving_work(lambda: residual, dp)
        sim._asm, sim._f, sim._tangent, sim._q = asm, f, tangent, q
        sim._p_prev2, sim._p_prev, sim._p, sim._a = sim._p_prev, p0, p, a
        sim.state = sim._make_state(step, t, p, v, dissipated, work, energies)
        return sim.state
