"""The rest-shape scenes: curled-tail, drooping-palm and turning-head.

Each is a built-in scene with ``[simulation] rest = "initial"`` and rod densities (written by
``tools/generate_rest_scenes.py``). The tests run each one, shortened where the whole run is
too slow for the suite, and hold every curve to within 2 % of its rest length at every step.
Measured over the whole runs (``ddbsc run NAME``; the arc length of every skeleton at every
step against the drawn one): curled-tail 0.37 %, drooping-palm 0.33 % (a frond blown toward
the crown), turning-head 0.034 %.
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

from ddbsc.dynamics.analysis import static_solve
from ddbsc.dynamics.constraints import RigidPath
from ddbsc.scenes import builtin_scenes, load_scene
from ddbsc.scenes.build import build_constraint, build_force

ROOT = Path(__file__).resolve().parents[2]
NAMES = ("curled-tail", "drooping-palm", "turning-head")
#: Curves that are scenery: their centres are held (a trunk, a head).
SCENERY = {"trunk", "head"}


def generator():
    spec = importlib.util.spec_from_file_location(
        "generate_rest_scenes", ROOT / "tools" / "generate_rest_scenes.py"
    )
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def arc_length(curve, n: int = 801) -> float:
    c = curve.skeleton(np.linspace(*curve.domain, n))
    return float(np.sum(np.hypot(*np.diff(c, axis=0).T)))


def step_all(name, steps=None):
    """Run a scene for ``steps`` steps (default: all); the bodies, the largest relative
    length change of each over every step, and the states of every step."""
    (run,) = load_scene(name).runs
    sims = run.simulations()
    rest = np.array([arc_length(b.curve) for b in run.bodies])
    worst = np.zeros(len(sims))
    history = []
    for _ in range(run.steps if steps is None else steps):
        states = [sim.step() for sim in sims]
        lengths = np.array([arc_length(s.curve) for s in states])
        worst = np.maximum(worst, np.abs(lengths / rest - 1))
        history.append(states)
    return run, worst, history


def tip(curve) -> np.ndarray:
    return curve.skeleton(curve.domain[1])


def test_the_generator_writes_the_builtin_files():
    """The scene files are what tools/generate_rest_scenes.py writes (edit the script)."""
    gen = generator()
    makers = {"curled-tail": gen.curled_tail, "drooping-palm": gen.drooping_palm}
    makers["turning-head"] = gen.turning_head
    for name, make in makers.items():
        assert (ROOT / "ddbsc" / "scenes" / f"{name}.toml").read_text() == make(), name


@pytest.mark.parametrize("name", NAMES)
def test_a_rest_shape_scene_with_greville_disks(name):
    assert name in builtin_scenes()
    scene = load_scene(name)
    assert scene.description.startswith("rest shape: ")
    (run,) = scene.runs
    assert run.rest == "initial"
    for body in run.bodies:
        curve = body.curve
        assert curve.degree == 3
        # Disks at the Greville abscissae of the clamped uniform knots: the parameter speed
        # of the drawn skeleton is nearly constant (measured: it varies by 16 % along the
        # tight curl of curled-tail, by 7 % along a lock, by 1 % along a frond).
        u = np.linspace(*curve.domain, 201)
        speed = np.hypot(*curve.skeleton(u, 1).T)
        assert speed.max() / speed.min() < 1.2, body.name
        # Rod densities: the bending density is EI / (2 a0^3) > 0 along the whole curve.
        assert np.all(body.material.density("beta11", u, 0 * u) > 0)


def test_curled_tail_flicks_and_springs_back_to_its_curl():
    """The whole run (2.5 s). Measured: the gust moves the tip by up to 106 mm (a third of the
    324 mm tail) at 0.74 s; at the end the tip is 3.4 mm from where it was drawn (the weight's
    sag) and within 0.01 mm of the static equilibrium under its weight; lengths within
    0.37 %."""
    run, worst, history = step_all("curled-tail")
    (body,) = run.bodies
    assert np.max(worst) < 0.02
    drawn = tip(body.curve)
    moved = np.array([np.hypot(*(tip(states[0].curve) - drawn)) for states in history])
    assert moved.max() > 80.0
    assert 0.6 < (1 + np.argmax(moved)) * run.dt < 0.9  # during and just after the gust
    final = history[-1][0].curve
    assert moved[-1] < 0.02 * arc_length(body.curve)
    constraints = [build_constraint(c, body) for c in body.constraints]
    forces = [build_force(f, body) for f in body.forces]
    grid = run.simulations()[0].plan.grid  # the run's own (the scene's grid_tolerance)
    rest = static_solve(
        body.curve, body.material, constraints=constraints, forces=forces, rest="initial",
        t=2.5, grid=grid,
    )  # fmt: skip
    assert np.hypot(*(tip(final) - tip(rest.curve))) < 0.5


def test_drooping_palm_droops_under_its_weight():
    """The first 0.8 s (the weight comes on over 0.6 s). Measured: the fronds' tips drop by
    200 to 270 mm (a frond is 449 mm long); lengths within 0.06 %. Over the whole 5 s run (wind from
    1.2 s to 3.3 s) the tips swing by up to 530 mm and end within 5.6 mm of the static
    equilibrium under their weight (1.2 % of a frond); lengths within 0.33 %."""
    run, worst, history = step_all("drooping-palm", 40)
    assert np.max(worst) < 0.02
    for body, state in zip(run.bodies, history[-1], strict=True):
        drop = tip(body.curve)[1] - tip(state.curve)[1]
        if body.name in SCENERY:
            assert drop == pytest.approx(0.0, abs=1e-6)
        else:
            assert drop > 150.0, body.name


def test_turning_head_hair_follows_the_head():
    """The first 0.9 s: the head tilts from 0 toward 30 degrees (0.5 s to 1.1 s; 23.7 degrees
    at 0.9 s). The roots are where the path puts them, and the hair turns with the head about
    the neck. Measured at 0.9 s: the tips have turned by 11 to 23 degrees (the longest locks
    lag most); lengths within 0.03 %. Over the whole 3.6 s run the tips swing by up to 70 mm
    and end within 0.8 mm of the static equilibrium under their weight."""
    steps = 72
    run, worst, history = step_all("turning-head", steps)
    assert np.max(worst) < 0.02
    spec = run.bodies[1].constraints[0]["path"]
    path = RigidPath(spec["times"], angle=spec["angle"], center=spec["center"])
    x, y, angle = path.at(steps * run.dt)
    assert angle == pytest.approx(23.7, abs=0.1)
    a = np.radians(angle)
    rot = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
    center = np.asarray(spec["center"], dtype=float)

    def bearing(point):  # direction of a point from the neck, degrees
        return np.degrees(np.arctan2(point[1] - center[1], point[0] - center[0]))

    turned = []
    for body, state in zip(run.bodies, history[-1], strict=True):
        held = [0, 1] if body.name not in SCENERY else list(range(body.curve.n_disks))
        carried = (body.curve.disks[held, :2] - center) @ rot.T + center + [x, y]
        np.testing.assert_allclose(state.curve.disks[held, :2], carried, atol=1e-6)
        if body.name not in SCENERY:
            turned.append(bearing(tip(state.curve)) - bearing(tip(body.curve)))
    assert len(turned) == 8
    assert min(turned) > 0.4 * angle
    assert max(turned) < 1.1 * angle
