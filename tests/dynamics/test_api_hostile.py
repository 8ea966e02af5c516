"""Hostile calls of the Python API raise a :class:`ddbsc.DDBSCError` subclass, nothing else.

:data:`CALLS` holds hostile calls that must raise a :class:`ddbsc.DDBSCError` (and, for
``evaluate(0.5, v=7)``, not return a point outside the region), each with the error it must
raise and the wrong outcome it must not have, and a few more of the same classes
(``static_solve(max_iter=0)`` raises ParameterError).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from ddbsc import (
    DDBSCError,
    DiskBSpline,
    DiskForce,
    Distributed,
    FixEnds,
    Gravity,
    Material,
    MaterialError,
    NormalLoad,
    ParameterError,
    PointForce,
    Simulation,
    SimulationError,
    assemble,
    modes,
    outline,
    region_mesh,
    sinusoid,
    static_solve,
)


def curve() -> DiskBSpline:
    return DiskBSpline([[0, 0, 0.05], [1, 0.3, 0.08], [2, 0.3, 0.08], [3, 0, 0.05]])


MATERIAL = Material(mu=30, gamma=10, alpha=40, beta=10)

#: id -> (call, the error it raises, what it did before)
CALLS = {
    "Gravity('down')": (lambda: Gravity("down"), ParameterError, "ValueError"),
    "evaluate('a', 0)": (lambda: curve().evaluate("a", 0), ParameterError, "ValueError"),
    "region_mesh(c, 0, 0)": (lambda: region_mesh(curve(), 0, 0), ParameterError, "ValueError"),
    "outline(c, -3)": (lambda: outline(curve(), -3), ParameterError, "ValueError"),
    "run(nan)": (
        lambda: list(Simulation(curve(), MATERIAL, dt=0.01).run(math.nan)),
        ParameterError,
        "ValueError",
    ),
    "modes(count=-1)": (
        lambda: modes(curve(), MATERIAL, constraints=[FixEnds()], count=-1),
        ParameterError,
        "ValueError",
    ),
    "static_solve(max_iter=0)": (
        lambda: static_solve(
            curve(), MATERIAL, constraints=[FixEnds()], forces=[Gravity([0, -1])], max_iter=0
        ),
        ParameterError,
        "IndexError (was UnboundLocalError)",
    ),
    "density of the wrong shape": (
        lambda: Simulation(curve(), Material(mu=lambda u, v: np.ones(3)), dt=0.01).step(),
        MaterialError,
        "ValueError",
    ),
    "Simulation(dt=1e300).step()": (
        lambda: Simulation(curve(), MATERIAL, dt=1e300).step(),
        ParameterError,
        "OverflowError",
    ),
    "Simulation(curve, None)": (
        lambda: Simulation(curve(), None),
        ParameterError,
        "AttributeError",
    ),
    "grid=(1e6, 1e4)": (
        lambda: Simulation(curve(), MATERIAL, grid=(1e6, 1e4)),
        ParameterError,
        "tried 74.5 GiB",
    ),
    "modes with mu = 0": (
        lambda: modes(curve(), Material(mu=0, alpha=1), constraints=[FixEnds()]),
        SimulationError,
        "LinAlgError",
    ),
    "evaluate(0.5, v=7)": (
        lambda: curve().evaluate(0.5, 7),
        ParameterError,
        "a point outside the region",
    ),
    # more of the same classes
    "skeleton('a')": (lambda: curve().skeleton("a"), ParameterError, "ValueError"),
    "jacobian(0.5, 3)": (lambda: curve().jacobian(0.5, 3), ParameterError, "outside the region"),
    "evaluate(0.5, nan)": (lambda: curve().evaluate(0.5, math.nan), ParameterError, "NaN"),
    "run('a')": (
        lambda: list(Simulation(curve(), MATERIAL, dt=0.01).run("a")),
        ParameterError,
        "ValueError",
    ),
    "run(callback=3)": (
        lambda: list(Simulation(curve(), MATERIAL, dt=0.01).run(1, callback=3)),
        ParameterError,
        "TypeError",
    ),
    "velocity='a'": (
        lambda: Simulation(curve(), MATERIAL, velocity="a"),
        ParameterError,
        "ValueError",
    ),
    "constraints=3": (
        lambda: Simulation(curve(), MATERIAL, constraints=3),
        ParameterError,
        "TypeError",
    ),
    "Distributed('x')": (lambda: Distributed("x"), ParameterError, "ValueError"),
    "NormalLoad('x')": (lambda: NormalLoad("x"), ParameterError, "ValueError"),
    "PointForce('a', 0, ...)": (lambda: PointForce("a", 0, [1, 1]), ParameterError, "accepted"),
    "DiskForce(1.5, ...)": (lambda: DiskForce(1.5, [1, 1, 1]), ParameterError, "accepted"),
    "sinusoid('a')": (lambda: sinusoid("a"), ParameterError, "accepted"),
    "density('nope')": (lambda: MATERIAL.density("nope", 0, 0), MaterialError, "AttributeError"),
    "region_mesh(c, 10**5, 10**5)": (
        lambda: region_mesh(curve(), 10**5, 10**5),
        ParameterError,
        "MemoryError",
    ),
    "assemble(grid=(nan, 5))": (
        lambda: assemble(curve(), MATERIAL, grid=(math.nan, 5)),
        ParameterError,
        "ValueError",
    ),
}


@pytest.mark.parametrize("case", list(CALLS), ids=list(CALLS))
@pytest.mark.filterwarnings("ignore::RuntimeWarning")
def test_hostile_calls_raise_ddbsc_errors(case):
    call, expected, _before = CALLS[case]
    with pytest.raises(expected) as info:
        call()
    assert isinstance(info.value, DDBSCError) and str(info.value)


def test_a_single_constraint_or_force_is_a_list_of_one():
    """``constraints=FixEnds()`` was a TypeError ('FixEnds' object is not iterable)."""
    one = Simulation(curve(), MATERIAL, constraints=FixEnds(), forces=Gravity([0, -1]), dt=0.01)
    many = Simulation(
        curve(), MATERIAL, constraints=[FixEnds()], forces=[Gravity([0, -1])], dt=0.01
    )
    assert one.step().p.tobytes() == many.step().p.tobytes()


def test_an_overflowing_step_is_a_simulation_error_and_keeps_the_state():
    sim = Simulation(curve(), MATERIAL, dt=1e150, forces=[Gravity([0, -1])])
    before = sim.state
    with pytest.raises(SimulationError):
        sim.step()
    assert sim.state is before


def test_v_on_the_envelope_is_accepted():
    c = curve()
    assert c.evaluate(0.5, 1.0).shape == (2,) and c.evaluate(0.5, -1.0 - 1e-13).shape == (2,)


def test_every_public_name_is_found_lazily():
    """``ddbsc`` imports its names when first asked for (so that ``import ddbsc.cli`` is
    light): each one of ``__all__`` must be in its table, and resolve."""
    import ddbsc

    assert sorted(ddbsc._WHERE) == sorted(ddbsc.__all__)
    for name in ddbsc.__all__:
        assert getattr(ddbsc, name) is not None
    assert ddbsc.material.DENSITIES  # a submodule, by attribute
    with pytest.raises(AttributeError):
        ddbsc.no_such_name  # noqa: B018
