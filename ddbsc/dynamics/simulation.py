"""The time loop: assemble, step, check, account for energy."""

from __future__ import annotations

import math
import numbers
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
import scipy.sparse as sp

from ..assembly import (
    GRID_MAX_POINTS,
    GRID_TOLERANCE,
    Assembly,
    AssemblyPlan,
    default_grid,
    grid_accuracy,
    held_radius_grid,
)
from ..batched import BatchedReduction, BlockDiagonal, inner
from ..errors import ConstraintError, ParameterError, SimulationError
from ..geometry.curve import DiskBSpline
from ..geometry.validity import StateCheck
from ..material import Material
from .alpha import AlphaParameters
from .checkpoint import checkpoint_of, restore
from .constraints import Constraint, reduce, reduce_like, stack
from .forces import StrandCurves, load_tangent, total_force
from .integrators import INERTIA, MASS, SCHEMES, Matrices, solve, velocity_estimate
from .monitor import Monitor, Watch
from .rest import rest_curves
from .schemes import scheme_for
from .schemes.alpha import driven_rates
from .substeps import HINT, advance, automatic_dt

#: Largest time step: beyond it dt**2 overflows (no simulation has a use for it).
MAX_DT = 1e150


@dataclass(frozen=True)
class State:
    """The curve at one instant of a simulation.

    Attributes
    ----------
    step : int
        Steps taken since the start (0 for the initial state).
    time : float
    p : ndarray, shape (3N,)
        Coordinates ``[x0, y0, r0, ...]``; for a batch of S strands, shape (S 3N,): the
        strands' coordinates one after another.
    velocity : ndarray, same shape as ``p``
    kinetic : float
        ``1/2 p'^T M p'`` (summed over the strands of a batch).
    potential : float
        ``1/2 p^T K p``.
    dissipated : float
        Energy removed by damping since the start.
    work : float
        Work done by the external forces since the start.
    """

    step: int
    time: float
    p: np.ndarray
    velocity: np.ndarray
    kinetic: float
    potential: float
    dissipated: float
    work: float
    degree: int = field(repr=False)
    knots: np.ndarray = field(repr=False)

    @property
    def energy(self) -> float:
        """Mechanical energy ``T + U``."""
        return self.kinetic + self.potential

    @property
    def strands(self) -> np.ndarray:
        """Coordinates per strand, shape (S, 3N) (S = 1 for a single curve)."""
        return self.p.reshape(-1, 3 * (self.knots.size - self.degree - 1))

    @cached_property
    def curves(self) -> tuple[DiskBSpline, ...]:
        """The curve of every strand at this instant (validated when first asked for)."""
        return tuple(DiskBSpline(q.reshape(-1, 3), self.degree, self.knots) for q in self.strands)

    @property
    def curve(self) -> DiskBSpline:
        """The curve at this instant (a single-curve simulation; see :attr:`curves`)."""
        if len(self.curves) != 1:
            raise AttributeError(f"this state holds {len(self.curves)} strands: use .curves")
        return self.curves[0]

    # -- output (the code is in ddbsc.output.notebook) ---------------------------------
    def to_meshio(self, material: Material | None = None, grid=None) -> dict:
        """The meshes of this instant: ``{"region", "outline", "skeleton", "disks"}`` ->
        ``meshio.Mesh``, with the fields of a frame file (:mod:`ddbsc.output.meshes`);
        energy densities need the ``material``."""
        from ..output.notebook import state_meshes

        return {k: v.to_meshio() for k, v in state_meshes(self, material, grid).items()}

    def to_pyvista(self, material: Material | None = None, grid=None):
        """The meshes of :meth:`to_meshio` as a ``pyvista.MultiBlock`` (needs pyvista)."""
        from ..output.notebook import multiblock, state_meshes

        return multiblock(state_meshes(self, material, grid))

    def _repr_png_(self) -> bytes | None:
        """The picture Jupyter shows: the curves with skeleton and control circles."""
        from ..output.notebook import state_png

        return state_png(self)


def _is_real(x) -> bool:
    """A real number that is not a bool (``True`` is no time step)."""
    return isinstance(x, numbers.Real) and not isinstance(x, bool | np.bool_)


def _check_strands(curves: tuple) -> None:
    if not curves or not all(isinstance(c, DiskBSpline) for c in curves):
        raise ParameterError("curve must be a DiskBSpline or a non-empty sequence of them")
    first = curves[0]
    for i, c in enumerate(curves[1:], 1):
        if c.degree != first.degree or not np.array_equal(c.knots, first.knots):
            raise ParameterError(
                f"the strands of a batch share degree and knots: strand {i} has degree "
                f"{c.degree} and {c.n_disks} disks, strand 0 degree {first.degree} and "
                f"{first.n_disks} disks"
            )


def _reductions(constraints, curves) -> list:
    """Each strand's :func:`reduce`; strands after the first with the same coordinate
    fixes take its reduction with their own values (:func:`reduce_like`)."""
    out = []
    for c, k in zip(constraints, curves, strict=True):
        like = None
        if out and c is constraints[0]:
            like = reduce_like(out[0], k)
        out.append(reduce(c, k) if like is None else like)
    return out


def _radii_held(reduction) -> bool:
    """Whether every control radius is fixed (not free, not driven): ``r'`` stays what it
    is."""
    G = sp.csr_array(reduction.G)
    radii = np.zeros(G.shape[0], dtype=bool)
    radii[2::3] = True
    if np.diff(G.indptr)[radii].any():
        return False
    return not any(np.any(np.asarray(cols) % 3 == 2) for cols, _ in reduction.driven)


def _uniform_loads(forces) -> bool:
    """Whether every force is uniform gravity (integrated exactly by the held-radius grid;
    a distributed load may vary across v in any way)."""
    from .forces import Gravity

    return all(type(f) is Gravity for per in forces for f in per)


def _per_strand(items, n: int, what: str) -> tuple[tuple, ...]:
    """A flat list (applies to every strand) or one list per strand -> one tuple per strand."""
    items = tuple(items)
    nested = items and all(isinstance(x, list | tuple) for x in items)
    if not nested:
        return (items,) * n
    if len(items) != n:
        raise ParameterError(f"{what}: {len(items)} lists given for {n} strands")
    return tuple(tuple(x) for x in items)


def _force_masks(forces: tuple[tuple, ...]):
    """None if every strand has the same forces, else ``[(force, strand mask), ...]``."""
    if all(f is forces[0] for f in forces):
        return None
    out: dict[int, tuple] = {}
    for s, strand in enumerate(forces):
        for force in strand:
            out.setdefault(id(force), (force, np.zeros(len(forces))))[1][s] += 1.0
    return list(out.values())


class Simulation:
    """A D-DBSC simulation of one curve, or of a batch of independent strands.

    A batch (hair, fur, leaves) is stepped as one vectorised system: the strands share
    the knot vector, degree, grid and material, and every kernel runs over all of them at
    once; their matrices are block-diagonal and solved together.

    Parameters
    ----------
    curve : DiskBSpline or sequence of DiskBSpline
        Initial shape (or one per strand); knots and degree stay fixed.
    material : Material
    constraints : iterable of Constraint, or one iterable per strand
        Linear constraints, reduced once to ``p = G q + q0`` (section 5.3); a flat list
        applies to every strand.
    forces : iterable of force objects, or one iterable per strand
        See :mod:`ddbsc.dynamics.forces`; a flat list applies to every strand.
    scheme : {"implicit", "explicit", "alpha"}
        Eq. (22)/(23) (first order, strongly dissipative), eq. (24)/(25) (second order,
        conditionally stable), or generalized-alpha (second order, implicit, Newton on the
        exact tangent; :mod:`ddbsc.dynamics.alpha`).
    dt : float
        Time step, > 0.
    grid : (int, int) or Grid, optional
        Assembly grid; default :func:`ddbsc.assembly.default_grid` (Gauss points, exact
        derivatives of J, the rule raised until K meets ``grid_tolerance`` on the initial
        curves), with 3 points across v instead of 4 where that is exact (every radius
        held and equal along each strand, gravity the only load:
        :func:`ddbsc.assembly.held_radius_grid`); a pair ``(nu, nv)`` is the paper's
        finite-difference grid.
    grid_tolerance : float or None, default 1e-6
        With the default grid: the relative error of K (in this material) that its rule
        must reach (:data:`ddbsc.assembly.GRID_TOLERANCE`), estimated on the initial
        curves' most demanding strands; an :class:`~ddbsc.errors.AccuracyWarning` says so
        when the cap of ``grid_max_points`` stops it short. None: the heuristic rule,
        unchecked. Ignored with a ``grid``.
    grid_max_points : int, default 32
        With the default grid: most Gauss points per knot span and across v it may use.
    inertia : {"consistent", "paper"}
        ``I p'`` in full (default) or the paper's literal ``int mu J^T s(t - dt)``.
    mass : {"current", "extrapolate"}
        Implicit scheme only: matrices at ``t + dt`` taken as ``M(t)`` or
        ``2 M(t) - M(t - dt)``.
    velocity : array_like, shape (3N,) or (S 3N,), optional
        Initial velocity (projected onto the constraints). Default zero.
    t0 : float
        Initial time.
    kernel : {"auto", "numba", "numpy"}
        Kernels of a Gauss grid (see :class:`ddbsc.assembly.AssemblyPlan`).
    rho_inf : float, default 0.8
        ``scheme="alpha"`` only: the spectral radius at infinite step size, in [0, 1]:
        1 keeps every frequency (no numerical dissipation), smaller values damp the
        frequencies the step does not resolve, 0 the most.
    newton_tol : float, default 1e-8
        ``scheme="alpha"``, and the implicit scheme with a rest shape: a step is accepted
        when the error Newton's iteration leaves (estimated from the last two corrections)
        is below this fraction of the step's motion.
    max_newton : int, default 12
        ``scheme="alpha"``, and the implicit scheme with a rest shape: Newton iterations
        allowed per step before the step fails. An alpha step Newton does not solve is
        taken again in substeps of ``dt / 2**k`` (k <= 6) as with ``tolerance`` (counted
        in ``substeps`` and ``rejected``); it fails only if those fail too. (A step the
        monitor refuses still raises: a smaller dt or ``tolerance`` is the user's call.)
    rest : None, "initial", DiskBSpline or sequence of DiskBSpline
        The shape the elastic energy is measured from (:mod:`ddbsc.assembly.rest`):
        None (default) is the paper's energy, measured from zero, exactly as without this
        option; "initial" the initial curve(s); or one rest curve per strand (a single one
        for every strand), on the same knots and degree.
    monitor : bool or Monitor, default True
        Check every step's energy balance and the growth of the state
        (:mod:`ddbsc.dynamics.monitor`); a step that fails the check raises a
        :class:`SimulationError` that names it and a smaller dt, and leaves the last good
        state. False: no checks. With ``inertia="paper"``, which is not energy consistent,
        the default checks only growth and steps that create half the energy in play
        (:data:`~ddbsc.dynamics.monitor.LITERAL_INERTIA`).
    tolerance : float, optional
        ``scheme="implicit"`` or ``"alpha"``: adaptive substeps. Each step of ``dt`` is
        taken in substeps ``dt / 2**k`` (k <= 6) chosen so that the local error estimate
        of every substep (``dt^2 |beta - 1/6| |a+ - a|`` for alpha, the third difference
        of the positions for the implicit scheme) stays below ``tolerance`` times the
        initial curves' extent; a substep above it is taken again at half the size, one
        far below it lets the next one double. A step that fails (Newton, an impossible
        state, the monitor) is also retried in halves. ``dt`` stays the step of the run:
        states, frames and ``state.step`` count whole steps. The tolerance bounds each
        substep's local error; the global error is what those add up to (on a stiff
        transient, alpha with ``tolerance=1e-6`` ends 2.4e-3 of the extent from a tight
        reference, 1e-3 gives 2e-2). The paper's implicit scheme is first order: its
        error is mostly its own damping, which the estimate does not see; for accuracy
        prefer ``scheme="alpha"``.

    With ``dt="auto"`` the step is chosen from the initial state's frequencies (the
    explicit scheme: 0.5 of its stability limit ``2 / omega_max``; the implicit ones: a
    hundredth of the slowest mode's period) and a failed step is retried in halves, as
    with ``tolerance``.

    Attributes
    ----------
    grid_accuracy : GridAccuracy or None
        What the default grid's check found (:class:`ddbsc.assembly.GridAccuracy`: the
        estimated error of K, the tolerance, whether it was met); None with a grid given
        or ``grid_tolerance=None``. :meth:`grid_error` estimates it again at the current
        shape.
    newton_iterations : int
        Newton iterations taken so far (``scheme="alpha"`` and the implicit scheme with a
        rest shape; 0 otherwise), beyond the first solve of each step: with
        ``state.step`` it gives the average per step.
    substeps, rejected : int
        Substeps taken and substeps rejected so far by ``tolerance`` or ``dt="auto"``
        (0 without them).

    Raises
    ------
    SimulationError
        From :meth:`step` when the state becomes non-finite, a radius reaches zero or the
        envelope is lost; the message names the step, the time and where on the curve.

    Examples
    --------
    >>> from ddbsc import DiskBSpline, Material, Simulation
    >>> from ddbsc.dynamics.constraints import FixEnds
    >>> from ddbsc.dynamics.forces import Gravity
    >>> curve = DiskBSpline([[0, 0, 0.05], [1, 0, 0.05], [2, 0, 0.05], [3, 0, 0.05]])
    >>> sim = Simulation(curve, Material(mu=1, gamma=1, alpha=1), constraints=[FixEnds()],
    ...                  forces=[Gravity([0, -1])], dt=0.01, grid=(41, 11))
    >>> final = list(sim.run(10))[-1]
    >>> final.step, round(final.time, 3)
    (10, 0.1)
    """

    def __init__(
        self,
        curve: DiskBSpline | Sequence[DiskBSpline],
        material: Material,
        *,
        constraints: Iterable[Constraint] | Sequence[Iterable[Constraint]] = (),
        forces: Iterable | Sequence[Iterable] = (),
        scheme: str = "implicit",
        dt: float = 0.008,
        grid=None,
        inertia: str = "consistent",
        mass: str = "current",
        velocity=None,
        t0: float = 0.0,
        kernel: str = "auto",
        rho_inf: float = 0.8,
        newton_tol: float = 1e-8,
        max_newton: int = 12,
        rest=None,
        monitor: bool | Monitor = True,
        tolerance: float | None = None,
        grid_tolerance: float | None = GRID_TOLERANCE,
        grid_max_points: int = GRID_MAX_POINTS,
    ):
        for name, value, allowed in (
            ("scheme", scheme, SCHEMES),
            ("inertia", inertia, INERTIA),
            ("mass", mass, MASS),
        ):
            if value not in allowed:
                raise ParameterError(f"{name} must be one of {allowed}, got {value!r}")
        self._auto = isinstance(dt, str) and dt == "auto"
        if self._auto:
            dt = 1.0  # chosen below, from the initial state
        elif not (_is_real(dt) and math.isfinite(dt) and dt > 0):
            raise ParameterError(f"dt must be a finite number > 0 or 'auto', got {dt!r}")
        if float(dt) > MAX_DT:  # dt**2 overflows a float beyond 1e154
            raise ParameterError(f"dt must be at most {MAX_DT:g}, got {dt!r}")
        if tolerance is not None:
            if scheme == "explicit":
                raise ParameterError(
                    "tolerance (adaptive substeps) is for the implicit schemes: the explicit "
                    "scheme's step is bounded by stability, use dt='auto'"
                )
            if not (_is_real(tolerance) and math.isfinite(tolerance) and tolerance > 0):
                raise ParameterError(f"tolerance must be a number > 0, got {tolerance!r}")
        self.tolerance = None if tolerance is None else float(tolerance)
        self._monitor = Monitor.from_option(monitor, inertia)
        if not isinstance(material, Material):
            raise ParameterError(f"material must be a Material, got {type(material).__name__}")
        if isinstance(constraints, Constraint):  # one constraint for the usual list of one
            constraints = [constraints]
        if hasattr(forces, "generalized"):
            forces = [forces]
        for name, items in (("constraints", constraints), ("forces", forces)):
            if isinstance(items, str | bytes) or not isinstance(items, Iterable):
                raise ParameterError(
                    f"{name} must be a list (or one list per strand), got {type(items).__name__}"
                )
        if not (_is_real(t0) and math.isfinite(t0)):
            raise ParameterError(f"t0 must be a finite number, got {t0!r}")
        self.scheme, self.inertia, self.mass, self.dt = scheme, inertia, mass, float(dt)
        if scheme == "alpha":
            if inertia != "consistent" or mass != "current":
                raise ParameterError(
                    "scheme 'alpha' evaluates M and the inertia term at every Newton iterate: "
                    "inertia must be 'consistent' and mass 'current'"
                )
            if not (_is_real(rho_inf) and math.isfinite(rho_inf)):
                raise ParameterError(f"rho_inf must be a number in [0, 1], got {rho_inf!r}")
            if not (_is_real(newton_tol) and 0 < newton_tol < 1):
                raise ParameterError(f"newton_tol must lie in (0, 1), got {newton_tol!r}")
            if not (isinstance(max_newton, int | np.integer) and max_newton >= 1):
                raise ParameterError(f"max_newton must be an integer >= 1, got {max_newton!r}")
        self._alpha = AlphaParameters.from_rho(rho_inf) if scheme == "alpha" else None
        self.newton_tol, self.max_newton = float(newton_tol), int(max_newton)
        self.newton_iterations = 0
        self.material = material
        curves = (curve,) if isinstance(curve, DiskBSpline) else tuple(curve)
        _check_strands(curves)
        self.n_strands = n = len(curves)
        self.constraints = _per_strand(constraints, n, "constraints")
        self.forces = _per_strand(forces, n, "forces")
        self._force_masks = _force_masks(self.forces)
        self.reduction = stack(_reductions(self.constraints, curves))
        if grid is None:  # the rule of the most demanding strand, checked in this material
            grid = default_grid(
                curves, grid_tolerance, grid_max_points, material=material, kernel=kernel
            )
        if _radii_held(self.reduction) and _uniform_loads(self.forces):
            grid = held_radius_grid(grid, curves[0].knots, material)
        #: What the default grid's check found (None with a grid given, or unchecked).
        self.grid_accuracy = getattr(grid, "accuracy", None)
        #: The rest curve of every strand, or None (the paper's energy, measured from zero).
        self.rest = rest_curves(rest, curves)
        self.plan = AssemblyPlan(
            curves[0], material, grid, strands=n, kernel=kernel, rest=self.rest
        )
        # Dense per-strand blocks when the strands are short and reduce alike.
        batched = BatchedReduction.from_parts(self.reduction.parts) if self.plan.dense else None
        #: The reduction the steps solve with (a :class:`~ddbsc.reduction.ReductionProtocol`):
        #: dense per-strand blocks where the strands batch, else :attr:`reduction` itself.
        self.step_reduction = self.reduction if batched is None else batched
        self._dense = batched is not None
        #: The scheme that takes a step (:mod:`ddbsc.dynamics.schemes`).
        self._scheme = scheme_for(scheme, self.rest is not None)
        self._degree, self._knots = curves[0].degree, curves[0].knots
        p0 = np.concatenate([k.p for k in curves])
        p = self.reduction.at(float(t0)).expand(self.reduction.project(p0))  # paths at t0
        #: The one test of a state (``geometry.validity``): what the curve constructor accepts.
        self.validity = StateCheck(self._knots, self._degree, n)
        problem = self.validity.problem(p)
        if problem is not None:
            raise ConstraintError(
                f"the constraints move the initial curve to an impossible one: {problem}"
            )
        try:
            v = np.zeros_like(p) if velocity is None else np.asarray(velocity, dtype=float)
        except (TypeError, ValueError):
            raise ParameterError(f"velocity must be {p.size} finite numbers") from None
        if v.shape != p.shape or not np.all(np.isfinite(v)):
            raise ParameterError(f"velocity must be {p.size} finite numbers, got shape {v.shape}")
        v = self.reduction.expand_velocity(self.reduction.project_velocity(v))
        if self._auto:
            self.dt = automatic_dt(self, p, float(t0))
        self._start(p, v, float(t0))
        self.substeps = self.rejected = 0
        self._substep = self.dt  # the substep size a refined run continues with
        extent = np.ptp(p.reshape(-1, 3)[:, :2], axis=0).max()
        #: The curves' initial extent: the length scale of ``tolerance`` and the monitor.
        self.extent = float(extent) if extent > 0 else 1.0
        self._watch = None
        if self._monitor is not None:
            self._watch = self._new_watch(p)

    # -- internals --------------------------------------------------------------------
    def _assemble(self, p: np.ndarray, t: float) -> tuple[Assembly, np.ndarray]:
        if self._alpha is not None:
            return self._assemble_tangent(p, t)[:2]
        return self._forces(Assembly(self.plan, p), p, t)

    def _new_watch(self, p: np.ndarray) -> Watch:
        sweep = np.zeros_like(p)
        sweep[0::3] = self.extent / self.dt  # every disk across the extent in one step
        floor = 1e-8 * float(self._asm.kinetic_energy(sweep))
        return Watch(self._monitor, self.state, p, self.extent, floor)

    def _assemble_tangent(self, p: np.ndarray, t: float):
        """The assembly with the tangent, the forces, and the tangent ``T`` of the residual
        ``K(p) p - f(p)`` (a BlockDiagonal on the dense path, sparse otherwise)."""
        n, strands = self.plan.n_disks, self.n_strands
        if self._force_masks is None:
            loads = load_tangent(self.forces[0], self.plan, p, t)
            field, dense = loads.field, loads.matrix
        else:
            field, dense = None, None
            for force, mask in self._force_masks:
                part = load_tangent((force,), self.plan, p, t)
                if part.field is not None:
                    add = mask[:, None, None, None] * part.field
                    field = add if field is None else field + add
                if part.matrix is not None:
                    rows = np.repeat(mask, 3 * n)[:, None]
                    dense = rows * part.matrix if dense is None else dense + rows * part.matrix
        asm, f = self._forces(Assembly(self.plan, p, tangent=True, loads=field), p, t)
        if self._dense:
            tangent = asm.blocks[3]
            if dense is not None:
                blocks = dense.reshape(strands, 3 * n, strands, 3 * n)
                tangent = tangent + BlockDiagonal(np.einsum("sisj->sij", blocks).copy())
        else:
            tangent = asm.H if dense is None else sp.csr_array(asm.H + dense)
        self._tangent = tangent
        return asm, f, tangent

    def _forces(self, asm: Assembly, p: np.ndarray, t: float) -> tuple[Assembly, np.ndarray]:
        n = self.plan.n_disks
        curves = StrandCurves(p.reshape(self.n_strands, n, 3), self._degree, self._knots)
        if self._force_masks is None:
            return asm, total_force(
                self.forces[0], curves[0] if len(curves) == 1 else curves, asm, t
            )
        f = np.zeros((self.n_strands, 3 * n))
        for force, mask in self._force_masks:
            f += mask[:, None] * force.generalized(curves, asm, t).reshape(self.n_strands, -1)
        return asm, f.ravel()

    def _start(self, p, v, t0):
        self._asm, self._f = self._assemble(p, t0)
        self._q = p  # where self._asm was assembled (the alpha scheme linearises there)
        self._prev_matrices = None
        dt = self._history_dt = self.dt
        self._p = p
        red = self.reduction
        driven_a = np.zeros_like(p)
        if red.driven:  # driven coordinates start at their path's velocity and acceleration
            v = v.copy()
            driven_rates(red.driven, t0, v, driven_a)
        if self.scheme in ("explicit", "alpha"):
            elastic = self._asm.K @ p if self.rest is None else self._asm.elastic_force
            rhs = self._f - elastic - self._asm.D @ v - self._asm.inertia(v)
            if red.driven:
                rhs = rhs - self._asm.M @ driven_a
            try:
                a = solve(red.reduce_matrix(self._asm.M), red.reduce_vector(rhs))
            except SimulationError as exc:  # a singular mass matrix
                raise SimulationError(
                    f"simulation failed at step 0 (t = {t0:.6g}): initial acceleration: {exc}",
                    step=0,
                    time=t0,
                ) from None
            a = red.expand_velocity(a) + driven_a
            self._a = a
            self._reaction = self._asm.M @ a - rhs  # the constraint forces at the start
            self._p_prev = p - dt * v + 0.5 * dt**2 * a
        else:
            self._p_prev = p - dt * v
            for cols, values in red.driven:  # the path's own motion from the first step
                self._p_prev[cols] = values(t0 - dt)
        # Chosen so that the three-point velocity estimate at the start equals v.
        self._p_prev2 = 2.0 * dt * v - 3.0 * p + 4.0 * self._p_prev
        self.state = self._make_state(0, t0, p, v, 0.0, 0.0)

    def _make_state(self, step, t, p, v, dissipated, work, energies=None) -> State:
        kinetic, potential = energies or (self._asm.kinetic_energy(v), self._asm.potential_energy())
        return State(
            step=step,
            time=t,
            p=p,
            velocity=v,
            kinetic=kinetic,
            potential=potential,
            dissipated=dissipated,
            work=work,
            degree=self._degree,
            knots=self._knots,
        )

    def _matrices(self, asm: Assembly, f: np.ndarray) -> Matrices:
        """M, D, K and f for the paper's schemes; with a rest shape, K is the tangent of the
        elastic force at the assembly's coordinates and f carries the rest of the force
        (``f - F(p) + T p``), so that ``f - K p = f - F(p)`` there."""
        if self._dense:
            m, d, k = asm.blocks[:3]
        else:
            m, d, k = asm.M, asm.D, asm.K
        if self.rest is not None:  # the tangent; sparse, as m is, where strands do not batch
            k = asm.stiffness() if self._dense else asm.H
            f = f - asm.elastic_force + k @ asm.p
        return Matrices(m, d, k, f)

    def _matrices_at_next(self) -> Matrices:
        now = self._matrices(self._asm, self._f)
        if self.scheme == "implicit" and self.mass == "extrapolate" and self._prev_matrices:
            old = self._prev_matrices
            return Matrices(2 * now.M - old.M, 2 * now.D - old.D, 2 * now.K - old.K, now.f)
        return now

    def _fail(self, step: int, t: float, what: str, hint: str = HINT) -> SimulationError:
        return SimulationError(
            f"simulation failed at step {step} (t = {t:.6g}): {what}; {hint}", step=step, time=t
        )

    def _check(self, p: np.ndarray, step: int, t: float) -> None:
        problem = self.validity.problem(p)
        if problem is not None:
            raise self._fail(step, t, problem)

    # -- public -----------------------------------------------------------------------
    def step(self) -> State:
        """Advance one time step and return the new :class:`State`.

        Raises
        ------
        SimulationError
            If the new state is not finite, a radius reaches zero, the region is lost, the
            system is singular or the arithmetic overflows; the state stays the last good one.
        """
        return advance(self)

    def _finish_step(
        self, step: int, t: float, p_new: np.ndarray, now: Matrices, reaction=None
    ) -> State:
        """Check and assemble the new state of a paper scheme's step; account for energy.

        ``reaction()`` gives the constraint forces ``M a + D v + K p + I v - f`` of the step
        (in full coordinates): their work on driven coordinates counts as external work.
        """
        s, dt = self.state, self.dt
        p, p_prev = self._p, self._p_prev
        self._check(p_new, step, t)
        try:
            asm, f_new = self._assemble(p_new, t)
        except FloatingPointError as exc:  # pragma: no cover - guarded by _check
            raise self._fail(step, t, str(exc)) from None
        v_new = velocity_estimate(self.scheme, self.inertia, p_new, p, p_prev, dt)
        # Checked before anything is replaced, so that a failed step leaves the last good state.
        energies = asm.kinetic_energy(v_new), asm.potential_energy()
        if not (math.isfinite(energies[0]) and math.isfinite(energies[1])):
            raise self._fail(step, t, "non-finite energy")
        f_old = self._f
        if self.mass == "extrapolate":  # only it reads them (and they hold (3N)^2 a strand)
            self._prev_matrices = self._matrices(self._asm, f_old)
        self._asm, self._f = asm, f_new
        dp = p_new - p
        dissipated = s.dissipated + inner(dp, now.D @ dp) / dt
        work = s.work + 0.5 * inner(f_old + self._f, dp) + self._driving_work(reaction, dp)
        self._p_prev2, self._p_prev, self._p = p_prev, p, p_new
        self.state = self._make_state(step, t, p_new, v_new, dissipated, work, energies)
        return self.state

    def _driving_work(self, reaction, dp: np.ndarray) -> float:
        """The work of the constraint forces on the driven coordinates over a step.

        ``reaction()`` is the constraint force of the step's equation in full coordinates.
        The explicit scheme balances forces at t (centred differences): its force does
        work over ``(p+ - p-)/2``; the implicit scheme balances at t+ (backward): its force
        does work over ``dp``, so that its balance never rises (taken over ``(p+ - p-)/2``
        the work lagged half a step and the balance of a strand on a turning head rose by
        a tenth of its energy in a step); the alpha scheme balances at t+ with the
        trapezoid of the last two forces over ``dp``.
        """
        driven = (self.step_reduction).driven
        if not driven or reaction is None:
            return 0.0
        force = reaction()
        if self._alpha is not None:
            force, self._reaction = 0.5 * (force + self._reaction), force
        elif self.scheme == "explicit":
            dp = 0.5 * (dp + self._p - self._p_prev)  # (p+ - p-) / 2
        return sum(inner(force[cols], dp[cols]) for cols, _ in driven)

    def _rest_matrix(self, blocks: np.ndarray):
        """Per-strand blocks (S, 3N, 3N) of a rest-shape tangent as the matrices here are
        kept: a BlockDiagonal on the batched path, else sparse."""
        if self._dense:
            return BlockDiagonal(blocks)
        return self.plan.scatter.sparse_from_dense(blocks)

    def grid_error(self) -> float:
        """Estimated relative error of K on this simulation's Gauss grid at the current
        shape: the largest over the strands checked by the default grid (the one with the
        largest ``|r'|/|c'|`` and the one that turns most within a span, now), against
        twice the points in both directions (:func:`ddbsc.assembly.grid_accuracy`).

        The grid stays what it was chosen for on the initial curves; this says what it is
        worth after the shape has changed (about 5 ms a strand).
        """
        from ..assembly.defaults import demanding_strands

        grid = self.plan.grid
        if not grid.exact:
            raise ParameterError("grid_error estimates the error of a Gauss grid only")
        curves = self.state.curves
        chosen = demanding_strands(curves)
        kernel = self.plan.kernel if self.plan.kernel in ("numba", "numpy") else "auto"
        return max(grid_accuracy(curves[i], grid, self.material, kernel) for i in chosen)

    def checkpoint(self) -> dict[str, np.ndarray]:
        """Everything needed to continue this run exactly: a dict of numpy arrays.

        Save it with ``np.savez`` and give it to :meth:`restore` on a Simulation built from
        the same scene; matrices are re-assembled from the saved coordinates, which is
        deterministic, so a resumed run equals an uninterrupted one to round-off.
        """
        return checkpoint_of(self)

    def restore(self, checkpoint) -> State:
        """Continue from a :meth:`checkpoint`; returns the restored state.

        Raises
        ------
        CheckpointError
            If ``checkpoint`` is not a checkpoint of a simulation of this size, or holds
            non-finite values, a negative or fractional step, or an impossible curve.
        """
        return restore(self, checkpoint)

    def run(
        self, n_steps: int, callback: Callable[[State], object] | None = None
    ) -> Iterator[State]:
        """Take ``n_steps`` steps, yielding each new state (the initial state is not yielded).

        ``callback(state)``, if given, is called with every new state before it is yielded.

        Raises
        ------
        ParameterError
            If ``n_steps`` is not a whole number >= 0, or ``callback`` is not callable.
        """
        whole = isinstance(n_steps, numbers.Integral) or (
            _is_real(n_steps) and math.isfinite(n_steps) and float(n_steps).is_integer()
        )
        if not (whole and not isinstance(n_steps, bool) and n_steps >= 0):
            raise ParameterError(f"n_steps must be a whole number >= 0, got {n_steps!r}")
        if callback is not None and not callable(callback):
            raise ParameterError(f"callback must be callable, got {type(callback).__name__}")
        return self._run(int(n_steps), callback)

    def _run(self, n_steps: int, callback) -> Iterator[State]:
        for _ in range(n_steps):
            state = self.step()
            if callback is not None:
                callback(state)
            yield state
