"""How a step of a :class:`~ddbsc.dynamics.simulation.Simulation` is taken around its
scheme: checked by the monitor, in adaptive substeps (``tolerance=``), halved where Newton
cannot solve it, and the step of ``dt="auto"``.

The scheme (:mod:`ddbsc.dynamics.schemes`) advances the simulation by ``sim.dt``; the
functions here choose that ``dt`` for each substep, rebuild the scheme's history for it,
estimate the substep's local error and put back the last good state when a substep is
rejected (:func:`ddbsc.dynamics.checkpoint.save`, :func:`~ddbsc.dynamics.checkpoint.load`).
"""

from __future__ import annotations

import dataclasses
from typing import TYPE_CHECKING

import numpy as np
import scipy.sparse as sp

from ..assembly import Assembly
from ..batched import BlockDiagonal
from ..errors import ParameterError, SimulationError
from .checkpoint import load, save
from .schemes.alpha import NewtonFailure

if TYPE_CHECKING:
    from .simulation import Simulation, State

#: What a failed step's message suggests when there is nothing more specific to say.
HINT = "try a smaller dt, the implicit scheme, or ConstantRadii()"

#: ``dt="auto"`` and ``tolerance``: the finest substep is the step / 2**MAX_HALVINGS.
MAX_HALVINGS = 6


def advance(sim: Simulation) -> State:
    """Advance ``sim`` by one step of ``sim.dt``: :meth:`Simulation.step
    <ddbsc.dynamics.simulation.Simulation.step>`.

    Without ``tolerance`` or ``dt="auto"`` one monitored step; an alpha step Newton does
    not solve is taken again in substeps (:func:`refined_step`), as every step is with
    them.

    Parameters
    ----------
    sim : Simulation

    Returns
    -------
    State
        The new state (also ``sim.state``).

    Raises
    ------
    SimulationError
        If the step cannot be taken; ``sim`` keeps its last good state.
    """
    if sim.tolerance is None and not sim._auto:
        if sim._alpha is None:
            return monitored_step(sim)
        saved = save(sim)
        try:
            return monitored_step(sim)
        except NewtonFailure:  # beyond Newton at this dt: the step in halves
            load(sim, saved)
            sim._substep = sim.dt / 2
            return refined_step(sim)
    return refined_step(sim)


def scheme_step(sim: Simulation) -> State:
    """One step of ``sim``'s scheme, an arithmetic overflow turned into a
    :class:`SimulationError`."""
    try:
        return sim._scheme.step(sim)
    except (OverflowError, FloatingPointError, ZeroDivisionError) as exc:
        s = sim.state
        raise sim._fail(s.step + 1, s.time + sim.dt, f"arithmetic overflow ({exc})") from None


def monitored_step(sim: Simulation, advise: bool = True) -> State:
    """One step of ``sim`` checked by its monitor; a step it refuses is undone and raises.

    Parameters
    ----------
    sim : Simulation
    advise : bool, default True
        Name a stable dt in the error (:func:`advice`: an eigenvalue problem; not for a
        substep that will be retried anyway).

    Returns
    -------
    State
    """
    if sim._watch is None:
        return scheme_step(sim)
    saved = save(sim)
    state = scheme_step(sim)
    problem = sim._watch.problem(state)
    if problem is not None:
        load(sim, saved)
        raise sim._fail(state.step, state.time, problem, advice(sim) if advise else HINT)
    return state


def refined_step(sim: Simulation) -> State:
    """One step of ``sim.dt`` in substeps (``tolerance``, ``dt="auto"``, halving).

    A substep whose local error (:func:`local_error`) exceeds the tolerance, or that
    fails, is taken again at half the size, down to ``dt / 2**MAX_HALVINGS``; after four
    substeps far below the tolerance the next one doubles. ``sim.dt`` stays the step and
    ``sim.state.step`` counts whole steps; the substep size carries over to the next step.

    Parameters
    ----------
    sim : Simulation

    Returns
    -------
    State

    Raises
    ------
    SimulationError
        If a substep of the finest size fails; ``sim`` keeps the state of the step's start.
    """
    nominal, start = sim.dt, save(sim)
    step, t = sim.state.step + 1, sim.state.time + nominal
    finest = nominal / 2**MAX_HALVINGS
    limit = np.inf if sim.tolerance is None else sim.tolerance
    done, h, streak = 0.0, min(sim._substep, nominal), 0
    try:
        while True:
            # h is the proposed substep; the last piece may be shorter (not proposed on)
            piece = nominal - done if nominal - done < h * (1 + 1e-9) else h
            resize(sim, piece)
            saved = save(sim)
            try:
                monitored_step(sim, advise=piece <= finest * (1 + 1e-9))  # the last try
                failed, error = False, local_error(sim, saved)
            except SimulationError:
                if piece <= finest * (1 + 1e-9):
                    raise
                failed, error = True, np.inf
            if failed or (error > limit and piece > finest * (1 + 1e-9)):
                load(sim, saved)
                sim.rejected += 1
                h, streak = piece / 2, 0
                continue
            sim.substeps += 1
            streak += 1
            done += piece
            # the local error goes as h^3: doubling costs 8x; after a few calm substeps
            # only (a step the monitor refused would be refused again at once)
            if error < limit / 8 and streak >= 4:
                h, streak = min(2 * h, nominal), 0
            if done >= nominal * (1 - 1e-12):
                break
    except SimulationError as exc:
        load(sim, start)
        detail = str(exc).split("): ", 1)[-1]
        raise SimulationError(
            f"simulation failed at step {step} (t = {t:.6g}) in substeps down to dt/"
            f"{2**MAX_HALVINGS}: {detail}",
            step=step,
            time=t,
        ) from None
    sim._substep, sim.dt = h, nominal
    sim.state = dataclasses.replace(sim.state, step=step, time=t)
    return sim.state


def local_error(sim: Simulation, saved: dict) -> float:
    """The local error estimate of the substep just taken, relative to the extent.

    Parameters
    ----------
    sim : Simulation
    saved : dict
        :func:`~ddbsc.dynamics.checkpoint.save` of ``sim`` before the substep.

    Returns
    -------
    float
        ``dt^2 |beta - 1/6| |a+ - a|`` for the alpha scheme, the third difference of the
        positions for the paper's schemes (driven coordinates left out), over
        ``sim.extent``; 0 without a tolerance.
    """
    if sim.tolerance is None:
        return 0.0
    if sim._alpha is not None:
        beta = sim._alpha.beta
        d = sim.dt**2 * abs(beta - 1.0 / 6.0) * (sim._a - saved["_a"])
    else:  # the third difference of the positions: the scheme's own truncation
        d = sim._p - 3 * sim._p_prev + 3 * sim._p_prev2 - saved["_p_prev2"]
    red = sim.step_reduction
    for cols, _ in red.driven:  # prescribed: their motion is the path's, not an error
        d[cols] = 0.0
    return float(np.abs(d).max()) / sim.extent


def resize(sim: Simulation, h: float) -> None:
    """Make ``h`` the step of ``sim``.

    The paper's schemes rebuild their history ``p(t - h)``, ``p(t - 2 h)`` from the
    state's velocity and acceleration (driven coordinates from their path); the alpha
    scheme keeps p, v, a.

    Parameters
    ----------
    sim : Simulation
    h : float
        The new step, > 0.
    """
    if h == sim._history_dt:
        sim.dt = h
        return
    if sim._alpha is None:
        old, p, v = sim._history_dt, sim._p, sim.state.velocity
        a = (p - 2 * sim._p_prev + sim._p_prev2) / old**2
        sim._p_prev = p - h * v + 0.5 * h**2 * a
        sim._p_prev2 = p - 2 * h * v + 2 * h**2 * a
        red = sim.step_reduction
        t = sim.state.time
        for cols, values in red.driven:
            sim._p_prev[cols], sim._p_prev2[cols] = values(t - h), values(t - 2 * h)
        sim._prev_matrices = None  # M(t - dt) of mass="extrapolate": not at t - h
    sim.dt = sim._history_dt = h


def omega_range(sim: Simulation, p: np.ndarray, t: float) -> tuple[float | None, float]:
    """The slowest positive and the fastest angular frequency of ``sim``'s linearisation.

    The generalized eigenvalues of the reduced stiffness and mass at ``p`` (the paper's
    K, or the tangent with a rest shape); above 3000 reduced coordinates on the sparse
    path only the fastest.

    Parameters
    ----------
    sim : Simulation
    p : ndarray, shape (S 3N,)
        The coordinates to linearise at.
    t : float
        The time of the forces.

    Returns
    -------
    slow : float or None
        None if no mode has a positive frequency (or only the fastest was computed).
    fast : float
    """
    import scipy.linalg as sla

    asm, f = sim._forces(Assembly(sim.plan, p), p, t)
    mats = sim._matrices(asm, f)
    red = sim.step_reduction
    K, M = red.reduce_matrix(mats.K), red.reduce_matrix(mats.M)
    if isinstance(K, BlockDiagonal):
        pairs = zip(K.blocks, M.blocks, strict=True)
    else:
        if K.shape[0] > 3000:  # the extremes only
            from scipy.sparse.linalg import eigsh

            top = eigsh(sp.csc_array(K), k=1, M=sp.csc_array(M), which="LA")[0]
            return None, float(np.sqrt(max(top[0], 0.0)))
        pairs = [(K.toarray(), M.toarray())]
    lam = np.concatenate([sla.eigvals(k, m).real for k, m in pairs])
    top = float(lam.max())
    positive = lam[lam > 1e-12 * top] if top > 0 else lam[:0]
    slow = float(np.sqrt(positive.min())) if positive.size else None
    return slow, float(np.sqrt(max(top, 0.0)))


def automatic_dt(sim: Simulation, p: np.ndarray, t: float) -> float:
    """The step of ``dt="auto"`` at the state ``p`` at time ``t``.

    The explicit scheme: 0.5 of its stability limit ``2 / omega_max``; the implicit ones:
    a hundredth of the slowest mode's period (:func:`omega_range`).

    Parameters
    ----------
    sim : Simulation
    p : ndarray, shape (S 3N,)
    t : float

    Returns
    -------
    float

    Raises
    ------
    ParameterError
        If the system has no stiffness to bound (explicit) or to resolve (implicit).
    """
    slow, fast = omega_range(sim, p, t)
    if sim.scheme == "explicit":
        if fast <= 0:
            raise ParameterError("dt='auto': the system has no stiffness to bound the step")
        return 1.0 / fast  # half the stability limit 2 / omega_max
    if slow is None:
        raise ParameterError(
            "dt='auto': no mode with a positive frequency to resolve (the system has no "
            "stiffness): give dt"
        )
    return 2 * np.pi / slow / 100.0


def advice(sim: Simulation) -> str:
    """What to do about a step of ``sim`` the monitor rejected.

    Parameters
    ----------
    sim : Simulation

    Returns
    -------
    str
        For the explicit scheme the stable dt of its fastest mode; for alpha with
        ``rho_inf`` above 0.8 a smaller one; else a quarter of dt, ``dt="auto"`` or a
        tolerance.
    """
    if sim.scheme == "explicit":
        try:
            fast = omega_range(sim, sim._p, sim.state.time)[1]
        except (ArithmeticError, ValueError, np.linalg.LinAlgError, SimulationError):
            fast = 0.0
        if fast > 0:
            return (
                f"omega_max dt = {fast * sim.dt:.3g} (the explicit scheme is stable below "
                f"2): use dt <= {1.0 / fast:.3g}, scheme='alpha', or dt='auto'"
            )
    if sim._alpha is not None and sim._alpha.rho_inf > 0.8:
        # rho_inf near 1 keeps an unresolved fast mode, which can create energy
        return (
            f"try dt = {sim.dt / 4:.3g}, rho_inf = 0.8 (it damps what dt does not "
            "resolve), dt='auto' or a tolerance"
        )
    return f"try dt = {sim.dt / 4:.3g}, dt='auto' or a tolerance"
