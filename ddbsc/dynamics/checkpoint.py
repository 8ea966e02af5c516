"""A simulation's state, saved and put back: in memory around a step, and as a checkpoint.

:func:`save` and :func:`load` keep what one step changes, so that a step that is rejected
(by the monitor, or a substep above the tolerance) leaves the last good state.
:func:`checkpoint_of` and :func:`restore` are :meth:`Simulation.checkpoint
<ddbsc.dynamics.simulation.Simulation.checkpoint>` and :meth:`Simulation.restore
<ddbsc.dynamics.simulation.Simulation.restore>`: the arrays a run continues from exactly.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING

import numpy as np

from ..errors import CheckpointError

if TYPE_CHECKING:
    from .simulation import Simulation, State

#: What one step (or substep) changes; saved before it, put back if it is rejected.
STEP_STATE = (
    "_p", "_p_prev", "_p_prev2", "_a", "_q", "_asm", "_f", "_tangent", "_prev_matrices",
    "_reaction", "state", "newton_iterations", "dt", "_history_dt",
)  # fmt: skip


def save(sim: Simulation) -> dict:
    """What a step of ``sim`` changes, as it is now (for :func:`load`).

    Parameters
    ----------
    sim : Simulation

    Returns
    -------
    dict
        The attributes of :data:`STEP_STATE` (None where unset) and the monitor's state.
    """
    saved = {k: getattr(sim, k, None) for k in STEP_STATE}
    if sim._watch is not None:
        saved["_watch"] = sim._watch.state()
    return saved


def load(sim: Simulation, saved: dict) -> None:
    """Put back what :func:`save` took from ``sim``.

    Parameters
    ----------
    sim : Simulation
    saved : dict
        The result of :func:`save` on the same simulation.
    """
    for k, v in saved.items():
        if k == "_watch":
            sim._watch.load(v)
        else:
            setattr(sim, k, v)


def checkpoint_of(sim: Simulation) -> dict[str, np.ndarray]:
    """Everything needed to continue ``sim`` exactly: a dict of numpy arrays.

    Parameters
    ----------
    sim : Simulation

    Returns
    -------
    dict of str to ndarray
        ``p``, ``p_prev``, ``p_prev2``, ``velocity`` and ``scalars`` (step, time,
        dissipated, work); with the alpha scheme also ``acceleration``,
        ``linearisation`` and, with driven coordinates, ``reaction``; ``monitor`` with a
        monitor, ``substep`` with ``tolerance`` or ``dt="auto"``.
    """
    s = sim.state
    out = {
        "p": sim._p.copy(),
        "p_prev": sim._p_prev.copy(),
        "p_prev2": sim._p_prev2.copy(),
        "velocity": s.velocity.copy(),
        "scalars": np.array([s.step, s.time, s.dissipated, s.work], dtype=float),
    }
    if sim._alpha is not None:
        out["acceleration"] = sim._a.copy()
        out["linearisation"] = sim._q.copy()
        if sim.reduction.driven:
            out["reaction"] = sim._reaction.copy()
    if sim._watch is not None:
        out["monitor"] = sim._watch.state()
    if sim.tolerance is not None or sim._auto:
        out["substep"] = np.array([sim._substep, sim._history_dt])
    return out


def restore(sim: Simulation, checkpoint: Mapping) -> State:
    """Continue ``sim`` from a :func:`checkpoint_of`; return the restored state.

    Parameters
    ----------
    sim : Simulation
        Built from the same scene as the simulation the checkpoint was taken of.
    checkpoint : mapping of str to array_like
        A :func:`checkpoint_of`, or what ``np.load`` reads back of one.

    Returns
    -------
    State
        The restored state (also ``sim.state``).

    Raises
    ------
    CheckpointError
        If ``checkpoint`` is not a checkpoint of a simulation of this size, or holds
        non-finite values, a negative or fractional step, or an impossible curve.
    """
    try:
        p, p_prev, p_prev2, v = (
            np.array(checkpoint[k], dtype=float) for k in ("p", "p_prev", "p_prev2", "velocity")
        )
        scalars = np.asarray(checkpoint["scalars"], dtype=float)
        if scalars.shape != (4,):
            raise ValueError(f"scalars have shape {scalars.shape}, expected (4,)")
        step, t, dissipated, work = scalars
    except (KeyError, TypeError, ValueError) as exc:
        raise CheckpointError(f"not a ddbsc checkpoint: {exc}") from None
    if any(a.shape != sim._p.shape for a in (p, p_prev, p_prev2, v)):
        raise CheckpointError(
            f"checkpoint is for {p.size // 3} disks, this simulation has {sim._p.size // 3}"
        )
    if not all(np.all(np.isfinite(a)) for a in (p, p_prev, p_prev2, v, scalars)):
        raise CheckpointError("checkpoint holds non-finite values")
    if step < 0 or not float(step).is_integer():
        raise CheckpointError(f"checkpoint step must be a whole number >= 0, got {step}")
    problem = sim.validity.problem(p)
    if problem is not None:
        raise CheckpointError(f"checkpoint holds an impossible curve: {problem}")
    q = p
    if sim._alpha is not None:
        try:
            keys = ("acceleration", "linearisation")
            keys += ("reaction",) * bool(sim.reduction.driven)
            a, q, *reaction = (np.array(checkpoint[k], dtype=float) for k in keys)
        except (KeyError, TypeError, ValueError) as exc:
            raise CheckpointError(f"not a checkpoint of the alpha scheme: {exc}") from None
        arrays = (a, q, *reaction)
        if any(x.shape != sim._p.shape or not np.all(np.isfinite(x)) for x in arrays):
            raise CheckpointError(
                "checkpoint acceleration, linearisation point or reaction has the wrong "
                "shape or is not finite"
            )
        if reaction:
            sim._reaction = reaction[0]
        problem = sim.validity.problem(q)
        if problem is not None:
            raise CheckpointError(f"checkpoint holds an impossible curve: {problem}")
        sim._a = a
    if sim.mass == "extrapolate":
        sim._asm, f_prev = sim._assemble(p_prev, t - sim.dt)
        sim._prev_matrices = sim._matrices(sim._asm, f_prev)
    sim._asm, sim._f = sim._assemble(q, t)
    sim._q, sim._p, sim._p_prev, sim._p_prev2 = q, p, p_prev, p_prev2
    sim.state = sim._make_state(int(step), float(t), p, v, float(dissipated), float(work))
    for key, size in (("monitor", 3), ("substep", 2)):
        if key not in checkpoint:
            continue
        values = np.asarray(checkpoint[key], dtype=float)
        if values.shape != (size,) or not np.all(np.isfinite(values)):
            raise CheckpointError(f"checkpoint {key} must be {size} finite numbers")
        if key == "monitor" and sim._watch is not None:
            sim._watch.load(values)
        elif key == "substep" and (sim.tolerance is not None or sim._auto):
            # the last piece of a step can exceed the proposed substep by round-off
            within = 0 < values[1] <= values[0] * (1 + 1e-9)
            if not (0 < values[0] <= sim.dt * (1 + 1e-12) and within):
                raise CheckpointError("checkpoint substep sizes are not within the step")
            sim._substep, sim._history_dt = float(values[0]), float(values[1])
    if sim._watch is not None and "monitor" not in checkpoint:
        sim._watch = sim._new_watch(sim._p)
    return sim.state
