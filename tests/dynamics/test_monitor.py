"""Steps that know when they are wrong: the run monitor, ``dt="auto"`` and ``tolerance``.

The stiff transient is a curve released far from its equilibrium (a half sine of amplitude
0.5 on a span of 3, ends fixed, radii constant); its fastest frequency grows several times
as it moves, so a dt that is stable at the start is not stable later. What the tests hold:

- an explicit step beyond the stability limit (``omega_max dt`` = 2.7 and 5 at the start)
  is refused at the first step, naming the step and a dt, with the last good state kept;
  without the monitor the same run goes on silently;
- a correct run (``omega_max dt = 1/16``) passes untouched, bit for bit as without it, and
  so does a curve at rest, whose energies are round-off;
- ``dt="auto"`` reaches a fine explicit run (itself 7e-4 of the extent from a DOP853
  solution at rtol 1e-12, measured when this test was written) within 3 % of the extent,
  retrying the steps the monitor refuses;
- ``tolerance`` substeps converge: a smaller tolerance, a smaller error;
- checkpoints carry the monitor and the substep size: a resumed run is the same run.
"""

from __future__ import annotations

import functools

import numpy as np
import pytest

from ddbsc import ConstantRadii, DiskBSpline, FixEnds, Material, Simulation, modes
from ddbsc.dynamics.monitor import Monitor
from ddbsc.errors import ParameterError, SimulationError

CONSTRAINTS = [FixEnds(), ConstantRadii()]
MATERIAL = Material(mu=1.0, gamma=0.0, alpha=1.0, beta=0.01)
_x = np.linspace(0.0, 3.0, 10)
TRANSIENT = DiskBSpline(np.c_[_x, 0.5 * np.sin(np.pi * _x / 3.0), np.full(10, 0.05)])
EXTENT = 3.0


@functools.cache
def omega_max() -> float:
    return float(modes(TRANSIENT, MATERIAL, constraints=CONSTRAINTS).frequencies[-1])


def simulation(**kw) -> Simulation:
    return Simulation(TRANSIENT, MATERIAL, constraints=CONSTRAINTS, **kw)


@functools.cache
def fine_state() -> np.ndarray:
    """The explicit run at omega_max dt = 1/16 to t = 1."""
    n = int(np.ceil(omega_max() / 0.0625))
    sim = simulation(scheme="explicit", dt=1.0 / n)
    for _ in sim.run(n):
        pass
    return sim.state.p


@pytest.mark.parametrize("factor", [2.7, 5.0])
def test_explicit_blow_up_is_refused_at_once(factor):
    sim = simulation(scheme="explicit", dt=factor / omega_max())
    before = sim.state
    with pytest.raises(SimulationError) as info:
        sim.step()
    message = str(info.value)
    assert "at step 1 " in message and "created energy" in message
    assert f"use dt <= {1.0 / omega_max():.3g}" in message
    assert info.value.step == 1
    assert sim.state is before  # the last good state is kept
    np.testing.assert_array_equal(sim.state.p, TRANSIENT.p)


@pytest.mark.parametrize("factor", [2.7, 5.0])
def test_without_the_monitor_the_blow_up_goes_on(factor):
    sim = simulation(scheme="explicit", dt=factor / omega_max(), monitor=False)
    for _ in sim.run(3):
        pass
    s = sim.state
    balance = s.energy + s.dissipated - s.work
    assert balance > 10 * simulation(scheme="explicit", dt=1e-3).state.energy


def test_a_correct_run_passes_untouched():
    n = int(np.ceil(omega_max() / 0.0625))
    watched = simulation(scheme="explicit", dt=1.0 / n)
    free = simulation(scheme="explicit", dt=1.0 / n, monitor=False)
    for a, b in zip(watched.run(n), free.run(n), strict=True):
        np.testing.assert_array_equal(a.p, b.p)
    assert watched.substeps == watched.rejected == 0


@pytest.mark.parametrize("scheme", ["explicit", "implicit", "alpha"])
def test_a_curve_at_rest_never_trips(scheme):
    curve = DiskBSpline([[0, 0, 0.1], [1, 0.5, 0.1], [2, -0.5, 0.1], [3, 0, 0.1]])
    sim = Simulation(curve, Material(mu=1.0), scheme=scheme, dt=0.008)  # mass only
    for _ in sim.run(20):
        pass
    np.testing.assert_allclose(sim.state.p, curve.p, atol=1e-12)


def test_auto_explicit_retries_what_the_monitor_refuses():
    sim = simulation(scheme="explicit", dt="auto")
    assert sim.dt == pytest.approx(1.0 / omega_max(), rel=1e-3)
    n = int(np.ceil(1.0 / sim.dt))
    sim = simulation(scheme="explicit", dt=1.0 / n)  # the same step, landing on t = 1
    sim._auto = True
    for _ in sim.run(n):
        pass
    assert sim.state.step == n and sim.state.time == pytest.approx(1.0)
    assert sim.rejected > 0 and sim.substeps > n
    assert np.abs(sim.state.p - fine_state()).max() / EXTENT < 0.03


@pytest.mark.parametrize("scheme", ["implicit", "alpha"])
def test_auto_implicit_resolves_the_slowest_mode(scheme):
    sim = simulation(scheme=scheme, dt="auto")
    slowest = modes(TRANSIENT, MATERIAL, constraints=CONSTRAINTS).frequencies[0]
    assert sim.dt == pytest.approx(2 * np.pi / slowest / 100, rel=1e-3)


def test_tolerance_converges():
    errors, counts = [], []
    for tolerance in (1e-3, 1e-5, 1e-6):
        sim = simulation(scheme="alpha", dt=0.05, tolerance=tolerance)
        for _ in sim.run(20):
            pass
        assert sim.state.step == 20 and sim.state.time == pytest.approx(1.0)
        errors.append(np.abs(sim.state.p - fine_state()).max() / EXTENT)
        counts.append(sim.substeps)
    assert errors[0] > errors[1] > errors[2]
    assert counts[0] < counts[1] < counts[2]
    assert errors[2] < 5e-3  # measured 2.4e-3 (7.7e-4 dt-controlled ~ a fixed dt of 1/1280)
    plain = simulation(scheme="alpha", dt=0.05)
    for _ in plain.run(20):
        pass
    assert np.abs(plain.state.p - fine_state()).max() / EXTENT > 4 * errors[2]


@pytest.mark.parametrize(
    "kw",
    [
        {"scheme": "alpha", "dt": 0.05, "tolerance": 1e-4},
        {"scheme": "implicit", "dt": 0.05, "tolerance": 1e-4},
        {"scheme": "explicit", "dt": "auto"},
    ],
)
def test_checkpoint_resume_is_the_same_run(kw):
    n = 8 if kw["dt"] == "auto" else 4
    whole = simulation(**kw)
    for _ in whole.run(2 * n):
        pass
    first = simulation(**kw)
    for _ in first.run(n):
        pass
    saved = first.checkpoint()
    assert "monitor" in saved and "substep" in saved
    second = simulation(**kw)
    second.restore(saved)
    for _ in second.run(n):
        pass
    np.testing.assert_array_equal(second.state.p, whole.state.p)


def test_alpha_without_dissipation_refused_for_created_energy_names_rho_inf_that_works():
    """rho_inf = 1 keeps every mode: on rest-shape strands an unresolved fast one creates
    13 % of the energy in play at step 208, and the refusal names rho_inf = 0.8, which runs
    the same steps through."""
    from ddbsc.bench import strands_simulation

    undamped = strands_simulation(4, "alpha", rest="initial", rho_inf=1.0)
    with pytest.raises(SimulationError, match=r"created energy.*rho_inf = 0\.8") as err:
        for _ in range(300):
            undamped.step()
    assert 150 < err.value.step < 300  # 208 here: a whip, where round-off grows fast
    advised = strands_simulation(4, "alpha", rest="initial", rho_inf=0.8)
    for _ in range(300):
        advised.step()


def test_a_checkpoint_restores_after_any_step_of_a_tolerance_run():
    """The last piece of a step can come out a round-off longer than the proposed substep
    (0.005000000000000001 after 0.005): restore took that for a damaged checkpoint (found
    in review: after steps 1-4 of a run, not from step 5 on)."""
    from ddbsc import FixDisks, Gravity
    from ddbsc.scenes.hair import hair_strands

    def make():
        return Simulation(
            hair_strands(2, length=1.0, disks=8, spread=0.5, radius=0.02, direction=0.0),
            Material(mu=1.0, gamma=0.5, alpha=5.0, beta=20.0),
            constraints=[FixDisks([0, 1], "xy"), ConstantRadii()], forces=[Gravity([0, -9.81])],
            scheme="alpha", dt=0.02, rest="initial", tolerance=1e-4,
        )  # fmt: skip

    run, saved = make(), []
    for _ in range(6):
        run.step()
        saved.append(run.checkpoint())
    uneven = [c["substep"] for c in saved if c["substep"][1] > c["substep"][0]]
    assert uneven, "no step ended on a piece longer than the substep: the case is gone"
    for checkpoint in saved:
        make().restore(checkpoint)


@pytest.mark.parametrize(
    ("kw", "words"),
    [
        ({"scheme": "explicit", "dt": 0.01, "tolerance": 1e-3}, "use dt='auto'"),
        ({"scheme": "alpha", "dt": 0.01, "tolerance": -1.0}, "tolerance must be a number > 0"),
        ({"scheme": "alpha", "dt": 0.01, "tolerance": "small"}, "tolerance must be"),
        ({"scheme": "alpha", "dt": "fast"}, "dt must be a finite number > 0 or 'auto'"),
        ({"scheme": "alpha", "dt": 0.01, "monitor": "yes"}, "monitor must be True, False"),
    ],
)
def test_parameter_errors(kw, words):
    with pytest.raises(ParameterError, match=words):
        simulation(**kw)


@pytest.mark.parametrize("field", ["balance", "per_step", "growth"])
@pytest.mark.parametrize("value", [0.0, -1.0, float("nan"), "x"])
def test_monitor_tolerances_are_checked(field, value):
    with pytest.raises(ParameterError, match=f"Monitor: {field} must be a number > 0"):
        Monitor(**{field: value})


def test_an_infinite_tolerance_is_not_checked():
    sim = simulation(scheme="explicit", dt=2.7 / omega_max(), monitor=Monitor(per_step=np.inf,
                     balance=np.inf))  # fmt: skip
    for _ in sim.run(2):  # energy created, coordinates not yet far
        pass
    assert sim.state.step == 2


def test_literal_inertia_gets_its_own_default_monitor():
    """Eq. (23)'s literal inertia term creates energy in a correct run (the validation
    report's section 5: one step of 5.1 %); its default monitor lets that run through and
    still refuses an unstable explicit step at once."""
    from ddbsc.dynamics.monitor import LITERAL_INERTIA

    assert simulation(inertia="paper")._monitor == LITERAL_INERTIA
    assert simulation(inertia="paper", monitor=Monitor())._monitor == Monitor()
    from validation.common import energy_history

    run = energy_history("explicit", "paper", "free", 2e-3, 0.15)
    assert run["failure"] is None
    e = run["T"] + run["U"]
    assert np.diff(e).max() > 0.04 * e.max()  # 0.051 of the energy in play: Monitor() refuses
    sim = simulation(scheme="explicit", inertia="paper", dt=2.7 / omega_max())
    with pytest.raises(SimulationError, match="at step 1 .*created energy"):
        sim.step()


def test_auto_without_stiffness_is_refused():
    curve = DiskBSpline([[0, 0, 0.1], [1, 0.5, 0.1], [2, -0.5, 0.1], [3, 0, 0.1]])
    with pytest.raises(ParameterError, match="dt='auto'"):
        Simulation(curve, Material(mu=1.0), scheme="explicit", dt="auto")


def test_a_stricter_monitor_is_used():
    sim = simulation(scheme="explicit", dt=0.5 / omega_max(), monitor=Monitor(per_step=1e-6))
    with pytest.raises(SimulationError, match="monitor per_step 1e-06"):
        for _ in sim.run(5):
            pass


def test_observers_see_every_check_in_their_block():
    """``observe`` sees every check of every run inside its block, nested blocks each see
    them, nothing is seen after the block; ``Monitor(on_check=...)`` sees its own runs'."""
    from ddbsc.dynamics.monitor import observe

    curve = DiskBSpline([[0, 0, 0.1], [1, 0.2, 0.1], [2, 0, 0.1], [3, 0.1, 0.1]])
    material = Material(mu=1.0, gamma=0.1, alpha=1.0, beta=0.1)
    outer, inner, own = [], [], []
    with observe(lambda state, problem: outer.append(problem)):
        sim = Simulation(curve, material, dt=0.01)
        list(sim.run(3))
        with observe(lambda state, problem: inner.append(problem)):
            list(sim.run(2))
    list(sim.run(2))
    assert outer == [None] * 5 and inner == [None] * 2
    mine = Simulation(
        curve, material, dt=0.01, monitor=Monitor(on_check=lambda s, p: own.append(s.step))
    )
    list(mine.run(3))
    assert own == [1, 2, 3]
    with pytest.raises(ParameterError):
        Monitor(on_check=3)
