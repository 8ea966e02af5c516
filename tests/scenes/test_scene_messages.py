"""Every schema error message stays what it is: a mutated full document against a recording.

:data:`FULL` sets every key of every table of the scene schema (each force, constraint and
profile type once). Each case deletes one key, replaces its value by a probe value, adds an
unknown key or changes a ``type``, and records what :func:`ddbsc.scenes.schema.validate`
says (the message, or ``None`` if the document is valid). ``tests/data/scene_messages.json``
holds today's messages; a restructuring of the schema must reproduce them exactly.

Regenerate it only for a change meant to alter messages, and say so in the commit::

    .venv/bin/python tests/scenes/test_scene_messages.py --write
"""

from __future__ import annotations

import copy
import json
import sys
from pathlib import Path

import pytest

from ddbsc.scenes.schema import SCENE, SchemaError, validate

PATH = Path(__file__).parents[1] / "data" / "scene_messages.json"

DISKS = [[0, 0, 0.1], [1, 0, 0.1], [2, 0, 0.1], [3, 0, 0.1], [4, 0, 0.1]]

CONSTRAINTS = [
    {"type": "fix_ends", "coords": "xy"},
    {"type": "fix_middle", "coords": "x"},
    {"type": "fix_disks", "disks": [0, -1], "coords": "xyr"},
    {"type": "constant_radii"},
    {"type": "pin_point", "u": 0.5, "position": [1.0, 2.0]},
    {"type": "linear", "A": [[1.0] + [0.0] * 14], "b": [0.0]},
]

FORCES = [
    {"type": "distributed", "value": [0, -1], "profile": {"type": "constant", "value": 2.0}},
    {"type": "gravity", "g": [0, -9.81], "profile": {"type": "ramp", "duration": 0.5}},
    {
        "type": "normal",
        "along_u": [1, 2, 3],
        "profile": {
            "type": "sinusoid",
            "frequency": 0.8,
            "amplitude": 0.5,
            "offset": 0.5,
            "phase": 0.1,
        },
    },
    {
        "type": "point",
        "u": 0.5,
        "v": 0.2,
        "force": [1, 0],
        "profile": {"type": "ramp", "duration": 1},
    },
    {"type": "disk", "disk": 2, "force": [0, 0, 1]},
    {
        "type": "gravity",
        "g": [1, 0],
        "profile": {
            "type": "product",
            "of": [
                {
                    "type": "gust",
                    "start": 0.1,
                    "rise": 0.2,
                    "hold": 0.3,
                    "fall": 0.4,
                    "amplitude": 2.0,
                    "base": 0.1,
                },
                {
                    "type": "sum",
                    "of": [
                        {"type": "keyframes", "times": [0, 1], "values": [1, 2]},
                        {"type": "constant", "value": 0.5},
                    ],
                },
            ],
        },
    },
    {
        "type": "disk",
        "disk": 1,
        "force": [0, 1, 0],
        "profile": {
            "type": "keyframes",
            "times": [0, 1, 2],
            "values": [1, 2, 0],
            "interpolation": "smooth",
        },
    },
]

#: Every key of every table of the schema.
FULL = {
    "scene": {"name": "full", "description": "every key"},
    "material": {
        "mu": {"along_u": [1, 2], "u": [0, 1]},
        "gamma": 0.5,
        "alpha": [1, 2],
        "beta": [0.1, 0.0, 0.2],
    },
    "simulation": {
        "scheme": "implicit",
        "inertia": "consistent",
        "mass": "current",
        "dt": 0.01,
        "duration": 0.1,
        "steps": 10,
        "grid": [21, 5],
    },
    "output": {"every": 2, "grid": [21, 5]},
    "curves": [
        {
            "name": "c",
            "color": "#2060e0",
            "disks": DISKS,
            "degree": 3,
            "knots": [0, 0, 0, 0, 0.5, 1, 1, 1, 1],
            "material": {"mu": 2, "alpha": 1},
            "constraints": copy.deepcopy(CONSTRAINTS),
            "forces": copy.deepcopy(FORCES),
        }
    ],
    "strands": [
        {
            "name": "s",
            "count": 3,
            "disks": 5,
            "degree": 3,
            "roots": {"line": [[0, 0], [1, 0]], "arc": [0, 0, 1, 0, 90], "box": [[0, 0], [1, 1]]}
            | {"jitter": 0.1},
            "length": 1.0,
            "radius": 0.01,
            "taper": 0.5,
            "direction": 90,
            "fan": 10,
            "direction_spread": 5,
            "length_spread": 0.1,
            "radius_spread": 0.1,
            "bend": 10,
            "bend_spread": 5,
            "curl": 0.1,
            "curl_spread": 0.2,
            "waves": 1.5,
            "seed": 1,
            "material": {"mu": 2},
            "constraints": [{"type": "constant_radii"}],
            "forces": [{"type": "gravity", "g": [0, -1]}],
        }
    ],
    "constraints": copy.deepcopy(CONSTRAINTS),
    "forces": copy.deepcopy(FORCES),
    "sweep": {"material.alpha": [1, 2]},
}

#: Values put in place of each key's value.
PROBES = [
    True,
    "s",
    "xyz",
    "xx",
    0,
    -1,
    2,
    1.5,
    [],
    [1],
    [1, 2],
    [1, 2, 3],
    [-1, 2],
    [2, 1],
    ["a"],
    [[1, 2]],
    [[1, 2, 3]],
    [{"a": 1}],
    {},
    {"k": 1},
    {"along_u": [1]},
    {"type": "constant"},
]


def tables(node, path=()):
    """Every table of a document with its path (a tuple of keys and indices)."""
    if isinstance(node, dict):
        yield path, node
        for key, value in node.items():
            yield from tables(value, (*path, key))
    elif isinstance(node, list):
        for i, value in enumerate(node):
            yield from tables(value, (*path, i))


def cases():
    """``(path, key, value)``: set ``key`` of the table at ``path`` to ``value`` (or delete)."""
    out = []
    for path, table in tables(FULL):
        if path[:1] == ("sweep",) or (path[:1] == ("curves",) and path[3:4] not in ((), (0,))):
            continue  # a curve's own lists are the same schema as the scene's: one entry each
        for key in table:
            out.append((path, key, "<delete>"))
            out.extend((path, key, probe) for probe in PROBES)
        out.append((path, "zz", 1))
        if "type" in table:
            out.extend((path, "type", v) for v in ("nope", "fix_ends", "gravity", "ramp"))
    return out


def message(path, key, value) -> str | None:
    doc = copy.deepcopy(FULL)
    node = doc
    for part in path:
        node = node[part]
    if value == "<delete>":
        del node[key]
    else:
        node[key] = copy.deepcopy(value)
    try:
        validate(doc, SCENE)
    except SchemaError as err:
        return str(err)
    return None


def compute() -> list[dict]:
    return [
        {"path": list(path), "key": key, "value": value, "message": message(path, key, value)}
        for path, key, value in cases()
    ]


@pytest.fixture(scope="module")
def recorded():
    return json.loads(PATH.read_text())


def test_the_full_document_is_valid():
    validate(copy.deepcopy(FULL), SCENE)


def test_same_cases(recorded):
    now = [(c["path"], c["key"], c["value"]) for c in compute()]
    assert now == [(c["path"], c["key"], c["value"]) for c in recorded]


def test_messages_unchanged(recorded):
    bad = []
    for case in recorded:
        now = message(tuple(case["path"]), case["key"], case["value"])
        if now != case["message"]:
            bad.append(f"{case['path']} {case['key']} = {case['value']!r}: {now!r}")
    assert not bad, "\n".join(bad[:20])


#: Checks against the curve (``ddbsc.scenes.build.check_references``): a table, the message.
REFERENCES = [
    (
        {"type": "fix_disks", "disks": [0, 5]},
        "constraints[0]: disk index 5 out of range for 5 disks",
    ),
    (
        {"type": "fix_disks", "disks": [-6]},
        "constraints[0]: disk index -6 out of range for 5 disks",
    ),
    (
        {"type": "disk", "disk": 7, "force": [0, 0, 1]},
        "forces[0]: disk index 7 out of range for 5 disks",
    ),
    (
        {"type": "pin_point", "u": 2.0},
        "constraints[0].u: must lie in the curve's domain [0.0, 1.0]",
    ),
    (
        {"type": "point", "u": -1, "force": [1, 0]},
        "forces[0].u: must lie in the curve's domain [0.0, 1.0]",
    ),
    (
        {"type": "point", "u": 0.5, "v": 2, "force": [1, 0]},
        "forces[0].v: must lie in [-1, 1], got 2.0",
    ),
    (
        {"type": "linear", "A": [[1, 0]], "b": [0]},
        "constraints[0].A: needs 15 columns (3 per disk)",
    ),
    (
        {"type": "linear", "A": [[1] + [0] * 14], "b": [0, 1]},
        "constraints[0].b: needs 1 entries (rows of A)",
    ),
]


def inline(value) -> str:
    """A TOML inline value of numbers, strings, arrays and tables."""
    if isinstance(value, dict):
        return "{" + ", ".join(f"{k} = {inline(v)}" for k, v in value.items()) + "}"
    if isinstance(value, list):
        return "[" + ", ".join(map(inline, value)) + "]"
    return json.dumps(value)


@pytest.mark.parametrize(("table", "expected"), REFERENCES)
@pytest.mark.parametrize("where", ["scene", "curve"])
def test_reference_messages_unchanged(tmp_path, table, expected, where):
    from ddbsc import SceneError
    from ddbsc.scenes import load_scene

    group = "forces" if table["type"] in ("disk", "point") else "constraints"
    entry = f"{group} = [{inline(table)}]\n"
    text = (
        (entry if where == "scene" else "")
        + "[material]\nmu = 1\ngamma = 1\nalpha = 1\n[simulation]\ndt = 0.01\nsteps = 2\n"
        + f"[[curves]]\ndisks = {inline(DISKS)}\n"
        + (entry if where == "curve" else "")
    )
    path = tmp_path / "scene.toml"
    path.write_text(text)
    with pytest.raises(SceneError) as info:
        load_scene(path)
    assert str(info.value) == f"{path}: curves[0]: {expected}"


if __name__ == "__main__":  # pragma: no cover
    if sys.argv[1:] != ["--write"]:
        sys.exit("usage: python tests/scenes/test_scene_messages.py --write")
    data = compute()
    PATH.write_text("[\n" + ",\n".join(json.dumps(c) for c in data) + "\n]\n")
    print(f"wrote {PATH}: {len(data)} cases, {sum(c['message'] is not None for c in data)} errors")
