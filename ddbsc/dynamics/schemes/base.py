"""The protocol of a time-stepping scheme, and what the paper's two schemes share.

A :class:`Scheme` advances a :class:`~ddbsc.dynamics.simulation.Simulation` by one step of
``sim.dt``: it reads the simulation's state (``sim.state``, the positions ``sim._p``,
``sim._p_prev``, ``sim._p_prev2``, the assembly ``sim._asm`` and forces ``sim._f`` at the
current instant) and the assembly services of the simulation (``sim._matrices``,
``sim._forces``, ``sim._assemble_tangent``, ``sim._check``, ``sim.step_reduction``), writes
the new state back and returns it.

Contact enters a scheme in one place: the generalized forces of an instant, which every
scheme takes from ``sim._forces(asm, p, t)`` (the paper's schemes at the step's start, the
alpha scheme at each iterate); a contact force belongs there, with its stiffness in
``sim._assemble_tangent`` for the schemes that linearise.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Protocol

from ...errors import SimulationError
from ..integrators import linear_system, solve, velocity_estimate

if TYPE_CHECKING:
    from ..simulation import Simulation, State


class Scheme(Protocol):
    """One time-stepping scheme.

    Attributes
    ----------
    name : str
        The ``scheme=`` value that selects it (``"implicit"``, ``"explicit"``, ``"alpha"``).
    """

    name: str

    def step(self, sim: Simulation) -> State:
        """Advance ``sim`` by ``sim.dt``; return the new state (also ``sim.state``).

        Raises
        ------
        SimulationError
            If the step cannot be taken; ``sim`` keeps its last good state.
        """
        ...


def linear_step(sim) -> State:
    """One step of a paper scheme (eq. 22 or 24) as ``A p+ = b``, reduced and solved."""
    s, dt = sim.state, sim.dt
    p, p_prev = sim._p, sim._p_prev
    step, t = s.step + 1, s.time + dt
    now = sim._matrices_at_next()
    if sim.inertia == "paper":
        paper = sim._asm.mass_projection(sim.plan.region_points(p_prev))
        inertia_force = None
    else:
        paper = None
        v = velocity_estimate(sim.scheme, sim.inertia, p, p_prev, sim._p_prev2, dt)
        inertia_force = sim._asm.inertia(v)
    A, b = linear_system(sim.scheme, dt, now, p, p_prev, inertia_force, paper)
    red = sim.step_reduction.at(t)  # driven coordinates at the new time
    try:
        q = solve(*red.reduce_system(A, b))
    except SimulationError as exc:  # a singular system
        raise SimulationError(
            f"simulation failed at step {step} (t = {t:.6g}): {exc}", step=step, time=t
        ) from None
    p_new = red.expand(q)
    scale = 4.0 * dt**2 if sim.scheme == "implicit" else dt**2
    return sim._finish_step(step, t, p_new, now, lambda: (A @ p_new - b) / scale)
