"""The paper's implicit scheme with a rest shape: ``K p+`` becomes ``F(p+)``, by Newton."""

from __future__ import annotations

import numpy as np

from ...errors import SimulationError
from ..integrators import Matrices, linear_system, solve, velocity_estimate


class ImplicitRest:
    """Eq. (22) with the elastic force of a rest shape (:mod:`ddbsc.assembly.rest`)."""

    name = "implicit"

    def step(self, sim):
        """The paper's implicit scheme (eq. 22) with a rest shape: ``K p+`` becomes the
        elastic force ``F(p+)``, solved by Newton's method on its exact tangent (M, D, the
        loads and the inertia term stay at t, as in the paper's scheme)."""
        s, dt = sim.state, sim.dt
        red = sim.step_reduction
        p, p_prev = sim._p, sim._p_prev
        step, t = s.step + 1, s.time + dt
        red = red.at(t)  # driven coordinates at the new time
        now = sim._matrices_at_next()
        v = velocity_estimate(sim.scheme, sim.inertia, p, p_prev, sim._p_prev2, dt)
        inertia_force = sim._asm.inertia(v)
        paper = None
        if sim.inertia == "paper":
            paper, inertia_force = sim._asm.mass_projection(sim.plan.region_points(p_prev)), None
        f = sim._f  # the loads at t
        force, tangent = sim._asm.elastic_force, now.K  # at the iterate, starting from p
        iterate, previous = p, np.inf
        scale = max(float(np.abs(p).max()), 1e-300)
        for iteration in range(sim.max_newton + 1):
            k_now = Matrices(now.M, now.D, tangent, f - force + tangent @ iterate)
            A, b = linear_system(sim.scheme, dt, k_now, p, p_prev, inertia_force, paper)
            try:
                q = solve(*red.reduce_system(A, b))
            except SimulationError as exc:
                raise SimulationError(
                    f"simulation failed at step {step} (t = {t:.6g}): {exc}", step=step, time=t
                ) from None
            new = red.expand(q)
            size = float(np.abs(new - iterate).max())
            motion = max(float(np.abs(new - p).max()), 1e-14 * scale)
            left = size * min(1.0, size / previous) if previous > 0 else size
            previous, iterate = size, new
            # the first solve has no previous correction to estimate what is left from
            if iteration > 0 and (left <= sim.newton_tol * motion or size <= 1e-10 * scale):
                break
            if iteration == sim.max_newton:
                raise sim._fail(
                    step, t, f"Newton's method did not converge in {sim.max_newton} iterations"
                )
            sim._check(iterate, step, t)
            sim.newton_iterations += 1
            _, force, blocks = sim.plan.rest.evaluate(iterate)
            tangent = sim._rest_matrix(blocks)
        return sim._finish_step(step, t, iterate, now, lambda: (A @ iterate - b) / (4 * dt**2))
