"""Independent references the studies and the tests measure the engine against.

Each shares as little as possible with what it checks:

- :func:`reference_solution`: the engine's own equations of motion integrated by scipy's
  ``solve_ivp`` (DOP853), sharing only the right-hand side (M, D, K, the inertia term) with
  the schemes;
- :func:`elastica_reference`: the inextensible elastica of a cantilever by ``solve_bvp``;
- closed forms: :func:`exact_frequencies` (string and beam), :data:`BETA_L` (cantilever);
- :func:`simulated_frequency`: the frequency a simulation oscillates at, measured from the
  zero crossings of a modal coordinate;
- :class:`Reference`: the exact-integrand assembly of :mod:`fem_reference` (scikit-fem), on
  the test load :func:`force_field`;
- :func:`greville`: Greville abscissae of clamped uniform knots;
- :func:`sampled_envelope_ratio`: ``max |r'| / |c'|`` sampled in every knot span (the engine's
  :func:`ddbsc.assembly.envelope_ratio` computes it its own way).
"""

from __future__ import annotations

import numpy as np
from scipy.integrate import solve_bvp, solve_ivp

from ddbsc import (
    ConstantRadii,
    DiskBSpline,
    FixEnds,
    Material,
    Simulation,
    assemble,
)
from ddbsc.assembly import (
    Assembly,
    AssemblyPlan,
    default_grid,
)
from ddbsc.dynamics.constraints import reduce
from ddbsc.geometry.bspline import clamped_uniform_knots


def fem_reference_module(use_fem: bool = True):
    """:mod:`fem_reference` if wanted and importable (it needs the ``fem`` extra), else None."""
    if not use_fem:
        return None
    try:
        import fem_reference
    except ImportError:  # pragma: no cover - depends on the checkout
        return None
    return fem_reference


#: Grid of the stand-in reference when :mod:`fem_reference` is not importable.
FALLBACK_GRID = (641, 161)


def force_field(u, v, t=0.0):
    """The non-uniform test load ``f(u, v)`` of the force-vector comparison, shape (..., 2)."""
    u, v = np.broadcast_arrays(np.asarray(u, float), np.asarray(v, float))
    return np.stack([np.cos(2.0 * u) + 0.3 * v, -1.0 + 0.5 * np.sin(3.0 * u) * v], axis=-1)


class Reference:
    """The target of the comparison: :mod:`fem_reference` at its defaults, or a fine engine grid.

    Attributes
    ----------
    name : str
        Human-readable description of the reference used.
    exact : bool
        True when :mod:`fem_reference` (exact-integrand quadrature) is used.
    """

    def __init__(self, use_fem: bool = True):
        self.fem = fem_reference_module(use_fem)
        self.exact = self.fem is not None
        if self.exact:
            self.name = (
                f"fem_reference (scikit-fem Gauss order {self.fem.DEFAULT_ORDER}, "
                f"refine {self.fem.DEFAULT_REFINE}, exact derivatives of J)"
            )
        else:
            self.name = (
                f"engine on the fine grid {FALLBACK_GRID} (fem_reference not used or not "
                "importable)"
            )

    def matrices(self, curve: DiskBSpline, material: Material) -> dict:
        """``{"M", "D", "K"}`` of the reference."""
        if self.exact:
            a = self.fem.assemble(curve, material)
        else:
            a = assemble(curve, material, grid=FALLBACK_GRID)
        return {"M": a.M, "D": a.D, "K": a.K}

    def force(self, curve: DiskBSpline) -> np.ndarray:
        if self.exact:
            return self.fem.distributed_force(curve, lambda u, v: force_field(u, v))
        return assemble(curve, Material(), grid=FALLBACK_GRID).distributed_force(force_field)

    def energy(self, curve: DiskBSpline, material: Material) -> float:
        if self.exact:
            return float(self.fem.energy(curve, material))
        return assemble(curve, material, grid=FALLBACK_GRID).potential_energy()

    def self_error(self, curve: DiskBSpline, material: Material) -> dict[str, float]:
        """Reference at its defaults against (order + 4, refine + 1): its own accuracy."""
        if not self.exact:
            return {}
        return self.fem.convergence(curve, material)


def sampled_envelope_ratio(curve: DiskBSpline, samples: int = 65) -> float:
    """``max |r'(u)| / |c'(u)|`` sampled in every knot span (the envelope needs it below 1)."""
    breaks = np.unique(curve.knots)
    t = np.linspace(0.0, 1.0, samples)
    u = np.clip((breaks[:-1, None] + np.diff(breaks)[:, None] * t).ravel(), *curve.domain)
    dc = np.asarray(curve.skeleton(u, 1))
    dr = np.asarray(curve.radius(u, 1))
    return float(np.max(np.abs(dr) / np.hypot(dc[:, 0], dc[:, 1])))


def exact_frequencies(material: Material, count: int = 3) -> np.ndarray:
    """``omega_n = sqrt((alpha (n pi)^2 + beta (n pi)^4) / mu)``, n = 1..count."""
    k = np.arange(1, count + 1) * np.pi
    a, b, mu = material.alpha11, material.beta11, material.mu
    return np.sqrt((a * k**2 + b * k**4) / mu)


#: The cantilever constants of Euler-Bernoulli: beta_n L for n = 1, 2, 3.
BETA_L = np.array([1.8751, 4.6941, 7.8548])


def greville(n: int, degree: int = 3) -> np.ndarray:
    """Greville abscissae of the clamped uniform knots of ``n`` disks, shape (n,).

    Control points there reproduce the linear parameterisation ``c(u) = (L u, 0)`` exactly
    (unit-speed in u up to the factor L).
    """
    t = clamped_uniform_knots(n, degree)
    return np.array([t[i + 1 : i + degree + 1].mean() for i in range(n)])


# -- the elastica by solve_bvp ------------------------------------------------------------------
def elastica_reference(
    load: float, length: float = 1.0, distributed: bool = False, tol: float = 1e-10
):
    """The inextensible elastica of a cantilever under a dead vertical load, by solve_bvp.

    ``theta`` is the tangent's angle below +x, ``x' = cos(theta)``, ``y' = -sin(theta)``:
    under a tip load P, ``EI theta'' + P cos(theta) = 0``; under a distributed load q (own
    weight), ``EI theta'' + q (L - s) cos(theta) = 0``; ``theta(0) = 0``, ``theta'(L) = 0``,
    ``x(0) = y(0) = 0``. ``load`` is ``P L^2 / EI`` or ``q L^3 / EI``; the load is raised in
    five steps, each solution the next one's guess.

    Returns
    -------
    scipy.integrate._bvp.BVPResult
        ``sol.x`` the arc lengths, ``sol.y`` shape (4, m): theta, theta', x, y.
    """

    def bc(ya, yb):
        return np.array([ya[0], yb[1], ya[2], ya[3]])

    s = np.linspace(0.0, length, 201)
    guess = np.zeros((4, s.size))
    guess[2] = s
    sol = None
    for a in np.linspace(0.0, load, 6)[1:]:

        def rhs(s, y, a=a):
            weight = (length - s) / length if distributed else 1.0
            return np.vstack(
                [y[1], -a / length**2 * weight * np.cos(y[0]), np.cos(y[0]), -np.sin(y[0])]
            )

        sol = solve_bvp(rhs, bc, s, guess, tol=tol, max_nodes=200_000)
        if not sol.success:  # pragma: no cover - the elastica is smooth
            raise RuntimeError(f"solve_bvp failed at load {a}: {sol.message}")
        s, guess = sol.x, sol.y
    return sol


#: Fixed ends and constant radii: the constraints of the release and transient studies.
CONSTRAINTS = (FixEnds(), ConstantRadii())


# -- the reference: the engine's own ODE by solve_ivp -------------------------------------------
def reference_solution(curve, material, times, rtol: float = 1e-12, constraints=CONSTRAINTS):
    """Positions (len(times), 3N) of eq. (19) released at rest from ``curve``, by
    ``solve_ivp`` (DOP853, ``atol = rtol / 10``) on ``G^T M G q'' = G^T (f - K p - D p' - I p')``
    with ``p = G q + q0`` (no load): an integrator that shares only the right-hand side (the
    assembly's M, D, K and inertia term) with the schemes."""
    red, plan = (
        reduce(tuple(constraints), curve),
        AssemblyPlan(curve, material, default_grid(curve, material=material)),
    )

    def rhs(t, y):
        q, qdot = np.split(y, 2)
        p, v = red.expand(q), red.expand_velocity(qdot)
        asm = Assembly(plan, p)
        force = -(asm.K @ p) - asm.D @ v - asm.inertia(v)
        mass = red.reduce_matrix(asm.M).toarray()
        return np.concatenate([qdot, np.linalg.solve(mass, red.reduce_vector(force))])

    y0 = np.concatenate([red.project(curve.p), np.zeros(red.free)])
    times = np.asarray(times, dtype=float)
    sol = solve_ivp(rhs, (0.0, times[-1]), y0, "DOP853", times, rtol=rtol, atol=0.1 * rtol)
    if not sol.success:  # pragma: no cover - the reference itself failed
        raise RuntimeError(f"reference solution failed: {sol.message}")
    return np.array([red.expand(q) for q in np.split(sol.y, 2)[0].T])


# -- the frequency a simulation oscillates at --------------------------------------------------
def simulated_frequency(
    curve, material, phi, omega, per_period: int, periods: int, constraints=CONSTRAINTS
) -> float:
    """The angular frequency the engine's explicit scheme oscillates at, started at rest on
    ``curve + 1e-6 phi / max|phi|`` (no damping): a line through the zero crossings of the
    modal coordinate ``phi^T M (p - p0)`` (linear interpolation between steps)."""
    dt = 2 * np.pi / omega / per_period
    start = curve.with_p(curve.p + 1e-6 * phi / np.abs(phi).max())
    sim = Simulation(
        start, material, constraints=constraints, scheme="explicit", dt=dt, monitor=True
    )
    mass = Assembly(
        AssemblyPlan(curve, material, default_grid(curve, material=material)), curve.p
    ).M
    states = list(sim.run(per_period * periods))
    q = np.array([phi @ (mass @ (s.p - curve.p)) for s in states])
    t = np.array([s.time for s in states])
    i = np.flatnonzero(np.sign(q[:-1]) != np.sign(q[1:]))
    zeros = t[i] - q[i] * (t[i + 1] - t[i]) / (q[i + 1] - q[i])
    half = np.polyfit(np.arange(zeros.size), zeros, 1)[0]
    return float(np.pi / half)
