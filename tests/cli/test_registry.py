"""The scene-type registry: every type declared once, read by the schema and the builders."""

from __future__ import annotations

import dataclasses
import json
import subprocess
import sys

import numpy as np
import pytest

from ddbsc import SceneError
from ddbsc.scenes import load_scene, registry
from ddbsc.scenes.registry import SceneType
from ddbsc.scenes.schema import CONSTRAINT, FORCE, PROFILE, SCENE, Field, numbers, validate

DISKS = [[0, 0, 0.1], [1, 0.2, 0.1], [2, 0, 0.1], [3, 0.1, 0.1], [4, 0, 0.1]]

#: Built-in types in the order of the error messages (and of the scene reference).
BUILTIN = {
    "constraint": ["fix_ends", "fix_middle", "fix_disks", "constant_radii", "pin_point", "linear"],
    "force": ["distributed", "gravity", "normal", "point", "disk"],
    "profile": ["constant", "ramp", "sinusoid", "gust", "keyframes", "product", "sum"],
}

ALL = [(kind, name) for kind in registry.KINDS for name in registry.types(kind)]


def inline(value) -> str:
    if isinstance(value, dict):
        return "{" + ", ".join(f"{k} = {inline(v)}" for k, v in value.items()) + "}"
    if isinstance(value, list):
        return "[" + ", ".join(map(inline, value)) + "]"
    return json.dumps(value)


def scene_text(constraints=(), forces=()) -> str:
    return (
        f"constraints = {inline(list(constraints))}\n"
        f"forces = {inline(list(forces))}\n"
        "[material]\nmu = 1\ngamma = 0.5\nalpha = 1\nbeta = 0.01\n"
        "[simulation]\ndt = 0.01\nsteps = 2\n"
        f"[[curves]]\ndisks = {inline(DISKS)}\n"
    )


def load(tmp_path, text):
    path = tmp_path / "scene.toml"
    path.write_text(text)
    return load_scene(path)


def table(kind: str, name: str) -> dict:
    return {"type": name, **registry.lookup(kind, name).example}


def test_the_builtin_types_in_order():
    assert {kind: list(registry.types(kind)) for kind in registry.KINDS} == BUILTIN
    assert list(CONSTRAINT.variants) == BUILTIN["constraint"]
    assert list(FORCE.variants) == BUILTIN["force"]
    assert list(PROFILE.variants) == BUILTIN["profile"]


@pytest.mark.parametrize(("kind", "name"), ALL)
def test_every_field_is_documented(kind, name):
    entry = registry.lookup(kind, name)
    assert entry.doc and entry.kind == kind and entry.name == name
    for key, spec in entry.fields.items():
        assert spec.doc, f"{kind} {name}.{key} has no doc"
        assert not (spec.required and spec.default is not None), f"{name}.{key}"
        assert isinstance(spec.unit, str)


def scene_fields(schema, path=""):
    """Every field of the scene's own tables (not the registered types)."""
    for key, spec in schema.items():
        yield f"{path}{key}", spec
        if isinstance(spec.table, dict):
            yield from scene_fields(spec.table, f"{path}{key}.")


def test_every_scene_field_is_documented():
    fields = dict(scene_fields(SCENE))
    assert {"simulation.dt", "curves.disks", "material.beta", "output.every"} <= fields.keys()
    assert [key for key, spec in fields.items() if not spec.doc] == []
    assert fields["simulation.dt"].unit == "s" and fields["simulation.duration"].unit == "s"


@pytest.mark.parametrize(("kind", "name"), ALL)
def test_every_type_round_trips_through_schema_and_builder(tmp_path, kind, name):
    """Its example table validates (defaults filled in), builds its engine object, and a
    simulation steps with it; a force with each profile type."""
    entry = registry.lookup(kind, name)
    if kind == "profile":
        spec = validate(table(kind, name), PROFILE)
        scale = entry.build(spec)
        values = [scale(t) for t in (0.0, 0.05, 0.3, 2.0)]
        assert all(np.isfinite(values))
        forces = [{"type": "gravity", "g": [0, -1], "profile": table(kind, name)}]
        scene = load(tmp_path, scene_text(forces=forces))
        (sim,) = scene.runs[0].simulations()
        assert [sim.forces[0][0].scale(t) for t in (0.0, 0.05, 0.3, 2.0)] == values
        sim.step()
        return
    group = {"constraint": "constraints", "force": "forces"}[kind]
    tables = [table(kind, name)]
    if kind == "force":
        tables += [
            {**table(kind, name), "profile": table("profile", p)} for p in BUILTIN["profile"]
        ]
    scene = load(tmp_path, scene_text(**{group: tables}))
    (run,) = scene.runs
    (body,) = run.bodies
    defaults = {key for key, spec in entry.fields.items() if spec.default is not None}
    for given, spec in zip(tables, getattr(body, group), strict=True):
        assert spec == validate(given, {"constraint": CONSTRAINT, "force": FORCE}[kind])
        assert set(spec) == set(given) | defaults
    (sim,) = run.simulations()
    built = getattr(sim, group)[0]
    assert len(built) == len(tables)
    assert all(isinstance(obj, entry.target) for obj in built)
    state = sim.step()
    assert np.all(np.isfinite(state.p))


def test_a_type_builds_what_its_table_says(tmp_path):
    """The builders pass every value on: a spot check of each built-in's attributes."""
    constraints = [table("constraint", name) for name in BUILTIN["constraint"]]
    constraints.remove(table("constraint", "fix_ends"))  # fix_disks holds the end disks
    forces = [table("force", name) for name in BUILTIN["force"]]
    forces[0]["profile"] = {"type": "ramp", "duration": 0.1}
    (run,) = load(tmp_path, scene_text(constraints, forces)).runs
    body = run.bodies[0]
    from ddbsc.scenes.build import build_constraint, build_force

    cons = [build_constraint(c, body) for c in body.constraints]
    assert [repr(c) for c in cons] == [
        "FixMiddle(coords='x')",
        "FixDisks([0, 4], coords='xy')",
        "ConstantRadii()",
        "PinPoint(0.5, position=[2.0, 0.5])",
        "LinearConstraint(m=1)",
    ]
    assert cons[-1].A.toarray()[0, [1, 13]].tolist() == [1.0, -1.0]
    distributed, gravity, normal, point, disk = (build_force(f, body) for f in body.forces)
    assert distributed.field.tolist() == [0.0, -1.0] and distributed.scale(0.05) == 0.5
    assert gravity.g.tolist() == [0.0, -9.81] and gravity.scale(123.0) == 1.0
    assert normal.along_u.tolist() == [1.0, 2.0, 1.0]
    assert (point.u, point.v, point.force.tolist()) == (0.5, 0.5, [0.0, -1.0])
    assert (disk.disk, disk.force.tolist()) == (4, [0.0, 0.0, 0.1])


@pytest.mark.parametrize(
    ("group", "entry", "expected"),
    [
        (
            "constraints",
            {"type": "fix_everything"},
            "constraints[0].type: unknown type 'fix_everything'; one of fix_ends, fix_middle, "
            "fix_disks, constant_radii, pin_point, linear",
        ),
        (
            "forces",
            {"type": "wind", "speed": 3},
            "forces[0].type: unknown type 'wind'; one of distributed, gravity, normal, point, disk",
        ),
        (
            "forces",
            {"type": "gravity", "g": [0, 1], "profile": {"type": "storm"}},
            "forces[0].profile.type: unknown type 'storm'; one of constant, ramp, sinusoid, "
            "gust, keyframes, product, sum",
        ),
        (
            "constraints",
            {"coords": "xy"},
            "constraints[0].type: missing; one of fix_ends, fix_middle, fix_disks, "
            "constant_radii, pin_point, linear",
        ),
    ],
)
def test_an_unregistered_type_gives_the_same_error_as_before(tmp_path, group, entry, expected):
    path = tmp_path / "scene.toml"
    path.write_text(scene_text(**{group: [entry]}))
    with pytest.raises(SceneError) as info:
        load_scene(path)
    assert str(info.value) == f"{path}: {expected}"


def test_lookup_of_an_unregistered_type():
    with pytest.raises(KeyError, match="no force type 'wind' is registered"):
        registry.lookup("force", "wind")


@pytest.fixture
def wind():
    """A force type declared by a test: a uniform field, scaled by a factor."""
    from ddbsc.dynamics.forces import Distributed

    @registry.scene_type(
        "force",
        "wind",
        fields={
            "speed": Field("list", required=True, check=numbers(2), doc="wind [vx, vy]"),
            "drag": Field("number", default=0.5, doc="force per unit area and speed"),
        },
        build=lambda spec, body, scale: Wind(np.array(spec["speed"]) * spec["drag"], scale),
        example={"speed": [1.0, 0.0]},
    )
    class Wind(Distributed):
        """A steady wind."""

    yield Wind
    registry.unregister("force", "wind")


def test_declaring_a_type_once_makes_it_valid_and_built(tmp_path, wind):
    assert list(registry.types("force"))[-1] == "wind"
    assert registry.lookup("force", "wind").doc == "A steady wind."
    forces = [{"type": "wind", "speed": [2.0, 0.0]}]
    (run,) = load(tmp_path, scene_text(forces=forces)).runs
    assert run.bodies[0].forces == [{"type": "wind", "speed": [2.0, 0.0], "drag": 0.5}]
    (sim,) = run.simulations()
    (force,) = sim.forces[0]
    assert isinstance(force, wind) and force.field.tolist() == [1.0, 0.0]
    path = tmp_path / "bad.toml"
    path.write_text(scene_text(forces=[{"type": "gale"}]))
    with pytest.raises(SceneError, match="one of distributed, gravity, normal, point, disk, wind$"):
        load_scene(path)
    path.write_text(scene_text(forces=[{"type": "wind"}]))
    with pytest.raises(SceneError, match=r"forces\[0\]\.speed: missing required key \(an array\)"):
        load_scene(path)


def test_registering_twice_or_badly_is_refused(wind):
    entry = registry.lookup("force", "wind")
    with pytest.raises(ValueError, match="already registered"):
        registry.register(entry)
    with pytest.raises(ValueError, match="unknown kind"):
        registry.register(SceneType("boundary", "x", {}, print, {}))
    with pytest.raises(ValueError, match="'type' is not a field"):
        registry.register(SceneType("force", "y", {"type": Field("str")}, print, {}))
    with pytest.raises(KeyError):
        registry.unregister("force", "gale")


def test_validation_builds_no_engine_object(tmp_path):
    """Loading validates every table and checks it against the curve, building nothing."""

    def refuse(*args):
        raise AssertionError("a builder was called while loading")

    constraints = [table("constraint", n) for n in ("fix_middle", "pin_point", "linear")]
    forces = [
        {**table("force", n), "profile": table("profile", "sinusoid")} for n in BUILTIN["force"]
    ]
    originals = {kind: dict(registry.types(kind)) for kind in registry.KINDS}
    try:
        for kind, entries in originals.items():
            for name in entries:
                registry.unregister(kind, name)
            for entry in entries.values():
                registry.register(dataclasses.replace(entry, build=refuse))
        (run,) = load(tmp_path, scene_text(constraints, forces)).runs
        assert len(run.bodies[0].forces) == 5
        with pytest.raises(AssertionError, match="a builder was called"):
            run.simulations()
    finally:
        for kind, entries in originals.items():
            for name in list(registry.types(kind)):
                registry.unregister(kind, name)
            for entry in entries.values():
                registry.register(entry)
    assert {kind: list(registry.types(kind)) for kind in registry.KINDS} == BUILTIN


def test_the_engine_imports_nothing_of_scenes():
    """forces and constraints declare their scene types through ``ddbsc.declarations``
    (standard library only): importing them imports no module of ``ddbsc.scenes``."""
    code = (
        "import json, sys, ddbsc.dynamics.forces, ddbsc.dynamics.constraints\n"
        "print(json.dumps(sorted(m for m in sys.modules if m.startswith('ddbsc.scenes'))))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert json.loads(out.stdout) == []
    from test_imports import imported

    outside = {
        m for m in imported("ddbsc.declarations") if m.split(".")[0] not in sys.stdlib_module_names
    }
    assert outside == set()
