"""Steps that know when they are wrong: the energy-balance and growth monitor of a run.

Every scheme keeps the balance ``B = E + dissipated - work - E(0)`` (``E = T + U``; work of
the loads and of driven anchors). A correct run keeps ``B`` near zero: the explicit scheme
and ``alpha`` to second order in dt, the paper's implicit scheme below zero (it dissipates
energy of its own). A step beyond the explicit scheme's stability limit, or a Newton
iteration that converged to nonsense, shows as energy created from nothing: ``B`` rises.
The monitor checks after every step, one-sided (energy lost is allowed), against the energy
in play ``S = max(E(0), max E, max |work|, dissipated)`` over the run so far:

- ``B > balance * S`` (default 0.2): the run has created a fifth of its energy;
- ``B_k - B_(k-1) > per_step * S`` (default 0.05): one step created 5 %;
- ``max |p - p(0)| > growth * size`` (default 1e4, ``size`` the initial curves' extent):
  the coordinates ran away (with the region still valid, energies may stay finite for a
  while).

Energies far below anything a picture shows are not judged: the energy in play is taken
at least ``1e-14`` of the kinetic energy of the curves moving by their extent in one step
(a motion of 1e-7 of the extent per step). A curve at rest, whose energies are round-off,
and the first steps of a strand set in motion from rest by a driven anchor, whose energy
grows from zero (one step's balance error is then a large part of a tiny energy), never
trip the per-step check; a blow-up passes that level within a step or two.

A correct run stays inside: the explicit scheme's balance is second order in dt, but it
swings during the violent start of a curve released far from equilibrium (on a stiff
transient whose fastest frequency grows eightfold as it moves, one step creates 1 % of the
energy in play at a dt of 1/32 of the initial stability limit and 7 % at 1/16, where the
run is off by 2 % of the curve's size and is stopped), and the paper's literal inertia
term, which is not energy consistent, adds its own drift (4 % in 15 steps of the golden
runs). So with ``inertia="paper"`` the default monitor is :data:`LITERAL_INERTIA`, which
does not judge the balance of the run and refuses a step only where it creates half the
energy in play. Beyond the stability limit the energy multiplies every step (by 6 at
``omega_max dt = 2.2``, by 26 at 2.7), so the first or second unstable step trips the
check. With ``dt="auto"`` a step that trips is taken again in halves instead.

Observers: ``Monitor(on_check=f)`` calls ``f(state, problem)`` after every check of a run
made with that monitor, and :func:`observe` installs such a callback for every run inside a
``with`` block (runs a function makes internally included), without changing their monitors:
``problem`` is the refusal's message, or None for a state that passed. The callbacks only
watch: what they return is ignored, and the run goes on (or stops) as it would without them.
:func:`observe` is scoped by :mod:`contextvars` (per thread and per asyncio task): runs in
other threads are not observed unless their context is copied.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from contextvars import ContextVar
from dataclasses import dataclass, field

import numpy as np

from ..errors import ParameterError


@dataclass(frozen=True)
class Monitor:
    """Tolerances of the run monitor (see the module docstring).

    Parameters
    ----------
    balance : float, default 0.2
        Largest rise of ``E + dissipated - work - E(0)``, relative to the energy in play
        (``math.inf``: not checked; likewise the others).
    per_step : float, default 0.05
        Largest rise of the balance in one step, relative to the energy in play.
    growth : float, default 1e4
        Largest ``max |p - p(0)|`` relative to the initial curves' extent.
    on_check : callable, optional
        ``on_check(state, problem)`` after every check (see :func:`observe`); not compared.
    """

    balance: float = 0.2
    per_step: float = 0.05
    growth: float = 1e4
    on_check: Callable[[object, str | None], object] | None = field(
        default=None, compare=False, repr=False
    )

    def __post_init__(self):
        for name in ("balance", "per_step", "growth"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and value > 0 and not math.isnan(value)):
                raise ParameterError(f"Monitor: {name} must be a number > 0, got {value!r}")
        if self.on_check is not None and not callable(self.on_check):
            raise ParameterError(f"Monitor: on_check must be callable, got {self.on_check!r}")

    @classmethod
    def from_option(cls, option, inertia: str = "consistent") -> Monitor | None:
        """A monitor from ``Simulation(monitor=...)``: True (the defaults, or
        :data:`LITERAL_INERTIA` for ``inertia="paper"``), False/None (no checks) or a
        :class:`Monitor`."""
        if option is True:
            return LITERAL_INERTIA if inertia == "paper" else cls()
        if option is False or option is None:
            return None
        if isinstance(option, Monitor):
            return option
        raise ParameterError(f"monitor must be True, False or a Monitor, got {option!r}")


#: The default monitor of a run with ``inertia="paper"``. Eq. (23)'s literal term is not
#: energy consistent: a correct run of that equation creates energy (5.1 % of the energy in
#: play in one step of a run of the validation report's section 5, whose spread of T + U
#: does not fall with dt). The run's balance is not judged, a step only where it creates
#: half the energy in play (an unstable step multiplies the energy several times).
LITERAL_INERTIA = Monitor(balance=math.inf, per_step=0.5)

_OBSERVERS: ContextVar[tuple[Callable, ...]] = ContextVar("ddbsc_monitor_observers", default=())


@contextmanager
def observe(on_check: Callable[[object, str | None], object]) -> Iterator[None]:
    """Call ``on_check(state, problem)`` after every check of the run monitor inside the
    ``with`` block, in every run with a monitor (``problem``: the refusal's message, or
    None). Blocks nest: each observer installed sees every check.

    Examples
    --------
    >>> refused = []
    >>> with observe(lambda state, problem: problem and refused.append(problem)):
    ...     pass  # runs here report their checks
    """
    if not callable(on_check):
        raise ParameterError(f"observe: on_check must be callable, got {on_check!r}")
    token = _OBSERVERS.set((*_OBSERVERS.get(), on_check))
    try:
        yield
    finally:
        _OBSERVERS.reset(token)


class Watch:
    """The monitor's running quantities for one run (E(0), the energy in play, the last
    balance); :meth:`problem` checks a new state and updates them only if it passes."""

    def __init__(self, monitor: Monitor, state, p0: np.ndarray, size: float, floor: float):
        self.monitor = monitor
        self.floor = max(float(floor), 0.0)
        self.e0 = float(state.energy)
        self.in_play = max(self.e0, 0.0)
        self.last = self._balance(state)
        self.p0 = p0.copy()
        self.size = max(float(size), 1e-300)

    def _balance(self, state) -> float:
        return float(state.energy + state.dissipated - state.work - self.e0)

    def problem(self, state) -> str | None:
        """What is wrong with ``state`` after the last accepted one, or None (then it is
        accepted: the running quantities move on). The observers (``Monitor.on_check``,
        :func:`observe`) are told the verdict."""
        problem = self._check(state)
        if self.monitor.on_check is not None:
            self.monitor.on_check(state, problem)
        for on_check in _OBSERVERS.get():
            on_check(state, problem)
        return problem

    def _check(self, state) -> str | None:
        m = self.monitor
        balance = self._balance(state)
        in_play = max(self.in_play, float(state.energy), abs(float(state.work)),
                      float(state.dissipated))  # fmt: skip
        moved = float(np.abs(state.p - self.p0).max())
        if moved > m.growth * self.size:
            return (
                f"the coordinates ran away: they moved {moved:.3g}, {moved / self.size:.3g} "
                f"times the curves' extent (monitor growth {m.growth:g})"
            )
        scale = max(in_play, self.floor)
        if scale > 0:
            rise = balance - self.last
            if rise > m.per_step * scale:
                return (
                    f"the step created energy: E + dissipated - work rose by {rise:.3g}, "
                    f"{rise / in_play:.2g} of the energy in play {in_play:.3g} (monitor "
                    f"per_step {m.per_step:g})"
                )
            if balance > m.balance * scale:
                return (
                    f"the run created energy: E + dissipated - work - E(0) = {balance:.3g}, "
                    f"{balance / in_play:.2g} of the energy in play {in_play:.3g} (monitor "
                    f"balance {m.balance:g})"
                )
        self.in_play, self.last = in_play, balance
        return None

    def state(self) -> np.ndarray:
        """The running quantities as an array (for checkpoints): E(0), in play, last."""
        return np.array([self.e0, self.in_play, self.last])

    def load(self, values) -> None:
        self.e0, self.in_play, self.last = (float(x) for x in values)


__all__ = ["LITERAL_INERTIA", "Monitor", "Watch", "observe"]
