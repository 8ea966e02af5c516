"""Time profiles of forces: gust pulses, keyframes, products and sums, in Python and scenes."""

from __future__ import annotations

import re

import numpy as np
import pytest

from ddbsc import ParameterError, gust, keyframes, product_of, ramp, sinusoid, sum_of
from ddbsc.errors import SceneError
from ddbsc.scenes import load_scene
from ddbsc.scenes.build import build_profile

T = np.linspace(-1.0, 4.0, 5001)


def values(profile, t=T):
    return np.array([profile(x) for x in t])


def test_gust_is_a_smooth_pulse():
    g = gust(start=1.0, rise=0.5, hold=1.0, fall=0.5, amplitude=2.0, base=0.1)
    y = values(g)
    assert np.allclose(y[T < 1.0], 0.1) and np.allclose(y[T > 3.0], 0.1)
    assert np.allclose(y[(T >= 1.5) & (T <= 2.5)], 2.1)
    assert y.max() == pytest.approx(2.1) and y.min() == pytest.approx(0.1)
    slope = np.diff(y) / np.diff(T)
    assert np.abs(np.diff(slope)).max() < 0.05  # the slope is continuous (raised cosines)
    assert g(1.25) == pytest.approx(1.1)  # half way up
    step = gust(0.0, 0.0, 1.0, 0.0)
    assert (step(-0.1), step(0.0), step(0.5), step(1.0)) == (0.0, 1.0, 1.0, 0.0)
    with pytest.raises(ParameterError, match="gust rise must be >= 0"):
        gust(0.0, -1.0, 1.0, 1.0)


def test_keyframes_linear_and_smooth():
    times, vals = [0.0, 1.0, 2.0, 3.0], [0.0, 1.0, 1.0, 0.0]
    linear = keyframes(times, vals)
    assert linear(0.5) == 0.5 and linear(-1.0) == 0.0 and linear(10.0) == 0.0
    smooth = keyframes(times, vals, "smooth")
    y = values(smooth)
    for t, v in zip(times, vals, strict=True):
        assert smooth(t) == pytest.approx(v)
    assert y.min() >= 0.0 and y.max() <= 1.0  # monotone cubic: no overshoot
    inside = (T > 0.01) & (T < 2.99)  # the end values hold outside: a kink at the ends
    slope = np.diff(y[inside]) / np.diff(T[inside])
    assert np.abs(np.diff(slope)).max() < 0.05  # continuous slope, unlike the linear one
    kinks = np.diff(np.diff(values(linear, T[inside])) / np.diff(T[inside]))
    assert np.abs(kinks).max() > 0.5
    assert keyframes([1.0], [0.3])(5.0) == 0.3
    for bad, message in (
        (([0, 0], [1, 2]), "strictly increasing"),
        (([0, 1], [1]), "as many times as values"),
        (([0, np.nan], [1, 2]), "finite"),
    ):
        with pytest.raises(ParameterError, match=message):
            keyframes(*bad)


def test_products_and_sums():
    g, s = gust(0.0, 0.2, 0.5, 0.3), sinusoid(2.0, offset=1.0)
    p, q = product_of(g, s), sum_of(g, s, ramp(1.0))
    for t in (0.0, 0.1, 0.4, 0.9, 2.0):
        assert p(t) == pytest.approx(g(t) * s(t))
        assert q(t) == pytest.approx(g(t) + s(t) + ramp(1.0)(t))


def test_scene_profiles_build_what_python_builds():
    spec = {
        "type": "product",
        "of": [
            {
                "type": "gust",
                "start": 0.1,
                "rise": 0.2,
                "hold": 0.3,
                "fall": 0.4,
                "amplitude": 2.0,
                "base": 0.0,
            },  # fmt: skip
            {
                "type": "sum",
                "of": [
                    {
                        "type": "keyframes",
                        "times": [0, 1],
                        "values": [1, 3],
                        "interpolation": "linear",
                    },  # fmt: skip
                    {"type": "constant", "value": 0.5},
                ],
            },
        ],
    }
    built = build_profile(spec)
    expected = product_of(
        gust(0.1, 0.2, 0.3, 0.4, 2.0), sum_of(keyframes([0, 1], [1, 3]), lambda t: 0.5)
    )
    for t in np.linspace(0, 1.5, 31):
        assert built(t) == pytest.approx(expected(t))


WINDY = """
[material]
mu = 1
gamma = 3
alpha = 2
beta = 6
[simulation]
dt = 0.02
steps = 10
[[curves]]
disks = [[0, 0, 0.02], [0.1, 0, 0.02], [0.3, 0, 0.02], [0.5, 0, 0.02], [0.6, 0, 0.02]]
[[constraints]]
type = "fix_disks"
disks = [0, 1]
[[constraints]]
type = "constant_radii"
[[forces]]
type = "distributed"
value = [0, 5]
profile = PROFILE
"""


@pytest.mark.parametrize(
    ("profile", "message"),
    [
        ('{ type = "keyframes", times = [0, 1], values = [0] }',
         "forces[0].profile.values: must have as many entries as times (2), got 1"),
        ('{ type = "product", of = [{ type = "keyframes", times = [1, 0], values = [0, 1] }] }',
         "forces[0].profile.of[0].times: must be strictly increasing"),
        ('{ type = "sum", of = [] }', "forces[0].profile.of: must list at least one profile"),
        ('{ type = "gust", rise = 0.1 }', "forces[0].profile.fall: missing required key"),
        ('{ type = "gust", rise = -0.1, fall = 1 }', "forces[0].profile.rise: must be >= 0"),
        ('{ type = "keyframes", times = [0, 1], values = [0, 1], interpolation = "cubic" }',
         "forces[0].profile.interpolation: must be one of 'linear', 'smooth'"),
    ],
)  # fmt: skip
def test_bad_profiles_in_scenes(tmp_path, profile, message):
    path = tmp_path / "s.toml"
    path.write_text(WINDY.replace("PROFILE", profile))
    with pytest.raises(SceneError, match=re.escape(message)):
        load_scene(path)


def test_deeply_nested_profiles_are_refused(tmp_path):
    profile = '{ type = "constant" }'
    for _ in range(40):
        profile = f'{{ type = "product", of = [{profile}] }}'
    path = tmp_path / "s.toml"
    path.write_text(WINDY.replace("PROFILE", profile))
    with pytest.raises(SceneError, match="nested more than (16|32)"):  # whichever bound first
        load_scene(path)


def test_a_gust_moves_the_strand_only_while_it_blows(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text(
        WINDY.replace("PROFILE", '{ type = "gust", start = 0.1, rise = 0.04, fall = 0.04 }')
    )
    (sim,) = load_scene(path).runs[0].simulations()
    tips = [sim.state.curve.disks[-1, 1]]
    for _ in range(10):
        tips.append(sim.step().curve.disks[-1, 1])
    assert abs(tips[5] - tips[0]) < 1e-15  # before t = 0.1: no load, at rest
    assert tips[-1] > tips[0] + 1e-6  # pushed up by the pulse
