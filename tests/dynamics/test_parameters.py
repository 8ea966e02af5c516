"""Parameters of the public API: what is refused, and with which error."""

import numpy as np
import pytest

from ddbsc import DiskBSpline, Material, MaterialError, ParameterError, Simulation

CURVE = DiskBSpline([[0, 0, 0.1], [1, 0, 0.1], [2, 0, 0.1], [3, 0, 0.1]])


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"dt": True}, "dt must be"),
        ({"dt": 0.0}, "dt must be"),
        ({"dt": float("inf")}, "dt must be"),
        ({"dt": "0.01"}, "dt must be"),
        ({"t0": float("nan")}, "t0 must be"),
        ({"scheme": "rk4"}, "scheme must be"),
        ({"inertia": "half"}, "inertia must be"),
        ({"mass": "future"}, "mass must be"),
        ({"velocity": np.ones(5)}, "velocity must be"),
        ({"grid": (4, 11)}, "at least 5 nodes"),
    ],
)
def test_simulation_refuses_bad_parameters(kwargs, match):
    with pytest.raises(ParameterError, match=match):
        Simulation(CURVE, Material(mu=1.0), **kwargs)


def test_numpy_scalars_are_numbers():
    assert Simulation(CURVE, Material(mu=1.0), dt=np.float32(0.01), t0=np.int64(2)).dt > 0


@pytest.mark.parametrize("value", ["12", b"12", True, -1.0, float("nan"), [[1, "a"]], 10**400])
def test_material_refuses_what_is_not_a_density(value):
    with pytest.raises(MaterialError, match="density mu"):
        Material(mu=value)
