"""A second-order implicit scheme: generalized-alpha with Newton iterations on the exact tangent.

The paper's implicit scheme (eq. 22) is first order and damps the motion strongly; the
explicit one is second order but only conditionally stable. This is the generalized-alpha
family in the Wood-Bossak-Zienkiewicz form (forces at ``t_{n+1}``), for
``M(p) p'' + D(p) p' + K(p) p = f(p, t) - I(p, p') p'`` (eq. 19)::

    M(p+) [(1 - am) a+ + am a] + D(p+) v+ + K(p+) p+ - f(p+, t+) + I(p+, v+) v+ = 0
    p+ = p + dt v + dt^2 ((1/2 - beta) a + beta a+),   v+ = v + dt ((1 - gamma) a + gamma a+)

with ``am = (rho_inf - 1) / (rho_inf + 1)``, ``gamma = 1/2 - am``, ``beta = (1 - am)^2 / 4``:
second order for every ``rho_inf`` in [0, 1], the spectral radius at infinite step size.
``rho_inf = 1`` is the trapezoidal rule (no numerical dissipation: for a linear system
energy is conserved exactly; here ``T + U`` is conserved to second order); smaller values
damp the unresolved high frequencies, ``rho_inf = 0`` the most.

Each step solves the nonlinear equation for ``p+`` by Newton's method with the Jacobian
``(1 - am)/(beta dt^2) M + gamma/(beta dt) D + T``, where ``T = d(K(p) p - f(p))/dp`` is the
exact tangent (:func:`ddbsc.dynamics.analysis.residual_tangent`). The first iteration starts
from the state's own assembly (the equations linearised about p). With the paper's energy
every iterate is assembled once, which gives its residual, its Jacobian and, for the one
accepted, the energies and the next step's start. With a rest shape an iterate needs no
matrices: its residual is exact from the point coefficients (``M a + D v + I v`` as one
sum, :meth:`ddbsc.assembly.AssemblyPlan.inertial_force`), the rest-shape force and the
loads, and the Jacobian takes the rest-shape tangent at the iterate with M, D and the
loads' stiffness of the step's start; the accepted state is assembled once. (On the
benchmark strands the iterates go as with every matrix at the iterate: 5.0 iterations a
step against 5.05 where the strands swing fastest, and 9 ms a step of 100 strands there
instead of 16.) A step is accepted when Newton's next correction is below ``newton_tol``
times the step's motion.

That Jacobian leaves out the derivatives of ``M(p) a``, ``D(p) v`` and ``I(p, v) v`` (in p,
and through ``v+`` in the velocity). Mostly this costs nothing (Newton still contracts by
1e-2 or better a correction), but as an end whips through (the stiff transient of the
validation report, omega_max rising from 93 to about 2300) their share grows: at the
solution of the failing steps, the fast Newton contracts by 0.36 (dt = T/320; mostly
``d(I v)/dv`` and ``d(I v)/dp``) and 0.43 (T/640; mostly ``d(M a)/dp``), too slowly for
``max_newton``. A step whose correction shrinks by less than ``EXACT_CONTRACTION`` (from
the third iteration on) therefore takes its remaining corrections on the whole Jacobian:
those terms as directional differences of the residual (one assembly each), by GMRES
preconditioned with the fast Jacobian
(``ddbsc.dynamics.schemes.alpha.GeneralizedAlpha.exact_correction``); the fast path is
unchanged where Newton converges. A step Newton cannot solve at all (at dt = T/160 the
solution lies outside Newton's reach even with the whole Jacobian: 25 iterations without
converging, 26 with a backtracking line search) is taken again in halves (as with
``tolerance``, counted in ``substeps`` and ``rejected``).
"""

from __future__ import annotations

from dataclasses import dataclass

from ..errors import ParameterError


@dataclass(frozen=True)
class AlphaParameters:
    """The coefficients of the scheme for a spectral radius ``rho_inf`` in [0, 1]."""

    rho_inf: float
    alpha_m: float
    gamma: float
    beta: float

    @classmethod
    def from_rho(cls, rho_inf: float) -> AlphaParameters:
        rho = float(rho_inf)
        if not 0.0 <= rho <= 1.0:
            raise ParameterError(f"rho_inf must lie in [0, 1], got {rho_inf!r}")
        am = (rho - 1.0) / (rho + 1.0)
        return cls(rho, am, 0.5 - am, 0.25 * (1.0 - am) ** 2)

    def acceleration(self, p, p0, v0, a0, dt: float):
        """``a+`` of the position ``p+`` (Newmark)."""
        return (p - p0 - dt * v0 - dt**2 * (0.5 - self.beta) * a0) / (self.beta * dt**2)

    def velocity(self, a, v0, a0, dt: float):
        """``v+`` of the acceleration ``a+`` (Newmark)."""
        return v0 + dt * ((1.0 - self.gamma) * a0 + self.gamma * a)

    def jacobian(self, M, D, T, dt: float):
        """``(1 - am)/(beta dt^2) M + gamma/(beta dt) D + T``."""
        return (
            (1.0 - self.alpha_m) / (self.beta * dt**2) * M + self.gamma / (self.beta * dt) * D + T
        )

    def residual(self, M, D, elastic, f, inertia, a, a0, v):
        """``M ((1 - am) a+ + am a) + D v+ + K p+ - f + I v+`` with ``elastic = K p+``."""
        inertial = M @ ((1.0 - self.alpha_m) * a + self.alpha_m * a0)
        return inertial + D @ v + elastic - f + inertia


__all__ = ["AlphaParameters"]
