"""Hostile input: malformed scenes and curves must end in the documented errors, quickly.

Every bad input must end in a :class:`ddbsc.DDBSCError` subclass from the Python API
(``SceneError`` from the loader, ``CurveError``, ``MaterialError``, ``ConstraintError`` from the
constructors), or, from the command line, in exit code 2 (1 for a simulation that fails while
running) with a single ``ddbsc: error: ...`` line on stderr and no traceback.

The generated scenes start from the built-in scene files: their text is truncated and garbled,
and their parsed documents are mutated (keys deleted, unknown keys added, values replaced by
values of the wrong type, NaN, infinities, zeros, negative numbers, huge numbers...) and
written back with the small TOML writer below.

Bugs found
----------
Every input here that gave another exception (or a traceback, or a multi-line error) was a bug
in another module; each has a regression test at the end of this file naming where it was. A
newly found one gets a strict xfail reproducer there and its (exception type, message) in
:data:`KNOWN_BUGS`, so that the property tests skip exactly that signature until it is fixed;
then the mark and the signature go. ``DDBSC_FUZZ_SCALE=N`` multiplies every example count.
"""

from __future__ import annotations

import copy
import datetime
import importlib.resources
import json
import math
import os
import re
import tempfile
import tomllib
from pathlib import Path

import numpy as np
import pytest
from conftest import valid_curves
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import event as _hypothesis_event
from hypothesis import strategies as st
from hypothesis.control import currently_in_test_context
from hypothesis.extra import numpy as hnp

import ddbsc
from ddbsc import (
    ConstantRadii,
    ConstraintError,
    CurveError,
    DDBSCError,
    DiskBSpline,
    FixDisks,
    FixEnds,
    FixMiddle,
    LinearConstraint,
    Material,
    MaterialError,
    PinPoint,
    SceneError,
    Simulation,
    reduce,
)
from ddbsc.cli import main
from ddbsc.errors import ParameterError
from ddbsc.scenes import load_scene
from ddbsc.scenes.schema import CURVE, SCENE

#: Multiplies every example count, for a longer campaign: ``DDBSC_FUZZ_SCALE=20 pytest ...``.
SCALE = max(1, int(os.environ.get("DDBSC_FUZZ_SCALE", "1")))

# No wall-clock bound on an example (hypothesis' deadline): how long one takes says how
# loaded the machine is, not whether the input was handled.
FAST = settings(deadline=None, max_examples=150 * SCALE)
MANY = settings(deadline=None, max_examples=300 * SCALE)
CLI = settings(
    deadline=None,
    max_examples=60 * SCALE,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)

#: Largest grid size a fuzzed scene may ask for before it is built. Larger grids are legal (up
#: to ddbsc.scenes.schema.MAX_GRID) but cost seconds and gigabytes per example; older schemas
#: accepted any size (the "huge-grid" case of SCENE_REGRESSIONS).
MAX_FUZZ_GRID = 300

pytestmark = pytest.mark.filterwarnings("ignore::RuntimeWarning")

#: Key names: any text but line breaks (a key with a line break is a known bug, below).
keys = st.text(alphabet=st.characters(blacklist_categories=("Cc", "Cs", "Zl", "Zp")), max_size=8)


# -- the built-in scenes --------------------------------------------------------------------
def _builtin_texts() -> dict[str, str]:
    root = importlib.resources.files("ddbsc.scenes")
    return {
        entry.name.removesuffix(".toml"): entry.read_text(encoding="utf-8")
        for entry in sorted(root.iterdir(), key=lambda e: e.name)
        if entry.name.endswith(".toml")
    }


def _few_strands(text: str) -> str:
    """A [[strands]] table of at most 40 strands: the examples are bounded by 5 s, and
    building 10,000 blades' constraints takes longer than that by itself (the full
    grass-field is loaded in tests/scenes/test_distributed.py)."""
    return re.sub(r"(?m)^count = (\d+)$", lambda m: f"count = {min(int(m[1]), 40)}", text)


BUILTIN_TEXT = {name: _few_strands(text) for name, text in _builtin_texts().items()}
BUILTIN_DOC = {name: tomllib.loads(text) for name, text in BUILTIN_TEXT.items()}
NAMES = sorted(BUILTIN_TEXT)
#: The scenes with [[curves]] (mutations of a curve's keys need one).
CURVE_NAMES = [name for name in NAMES if BUILTIN_DOC[name].get("curves")]
#: The scenes loaded by name, as they are: all but the 10,000 blades of grass-field.
LOADABLE_NAMES = [name for name in NAMES if name != "grass-field"]


# -- a tiny TOML writer -----------------------------------------------------------------------
def toml_string(text: str) -> str:
    """A TOML basic string: quotes, backslashes and control characters escaped."""
    out = []
    for ch in text:
        if ch in '"\\':
            out.append("\\" + ch)
        elif ord(ch) < 0x20 or ord(ch) == 0x7F:
            out.append(f"\\u{ord(ch):04x}")
        else:
            out.append(ch)
    return '"' + "".join(out) + '"'


def toml_key(key: str) -> str:
    return toml_string(key)


def toml_value(x) -> str:
    """One TOML value, inline (tables as ``{...}``, arrays as ``[...]``)."""
    if isinstance(x, bool):
        return "true" if x else "false"
    if isinstance(x, int):
        return str(x)
    if isinstance(x, float):
        if math.isnan(x):
            return "nan"
        if math.isinf(x):
            return "inf" if x > 0 else "-inf"
        return repr(x)
    if isinstance(x, str):
        return toml_string(x)
    if isinstance(x, datetime.date | datetime.time):
        return x.isoformat()
    if isinstance(x, dict):
        return "{" + ", ".join(f"{toml_key(k)} = {toml_value(v)}" for k, v in x.items()) + "}"
    if isinstance(x, list | tuple):
        return "[" + ", ".join(toml_value(v) for v in x) + "]"
    raise TypeError(f"no TOML for {x!r}")


def dumps(doc: dict) -> str:
    return "".join(f"{toml_key(k)} = {toml_value(v)}\n" for k, v in doc.items())


def _same(a, b) -> bool:
    """Equality that counts NaN equal to NaN."""
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(_same(a[k], b[k]) for k in a)
    if isinstance(a, list) and isinstance(b, list):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b, strict=True))
    return type(a) is type(b) and a == b


@settings(max_examples=100 * SCALE, deadline=None)
@given(st.dictionaries(st.text(max_size=5), st.deferred(lambda: hostile_values), max_size=4))
def test_the_toml_writer_round_trips_any_document(doc):
    assert _same(tomllib.loads(dumps(doc)), doc)


@pytest.mark.parametrize("name", NAMES)
def test_the_toml_writer_round_trips_the_builtin_scenes(name):
    assert _same(tomllib.loads(dumps(BUILTIN_DOC[name])), BUILTIN_DOC[name])


# -- known bugs: signatures of exceptions that other modules should not raise ---------------
#: (exception type, text in its message) of open bugs, each with a strict xfail test below.
KNOWN_BUGS: tuple[tuple[type, str], ...] = (
    # None open: every bug found has been fixed and has a regression test below. Add the
    # (exception type, message text) of a newly found one here, with a strict xfail reproducer.
)


def event(text: str) -> None:
    """Record an outcome for ``--hypothesis-show-statistics`` (ignored outside a given test)."""
    if currently_in_test_context():
        _hypothesis_event(text)


def known_bug(exc: BaseException) -> bool:
    return any(isinstance(exc, kind) and text in str(exc) for kind, text in KNOWN_BUGS)


# -- checking one scene ----------------------------------------------------------------------
def _grids_ok(doc) -> bool:
    """False if any ``grid`` array in the document asks for more than MAX_FUZZ_GRID nodes."""
    if isinstance(doc, dict):
        for key, value in doc.items():
            if key == "grid" and isinstance(value, list):
                if any(isinstance(a, int) and a > MAX_FUZZ_GRID for a in value):
                    return False
            elif not _grids_ok(value):
                return False
    if isinstance(doc, list):
        return all(_grids_ok(x) for x in doc)
    return True


def write_scene(text: str, folder: Path) -> Path:
    path = folder / "scene.toml"
    path.write_text(text, encoding="utf-8")
    return path


def check_loader(text: str) -> str:
    """Load a scene text and build its simulations; only SceneError may come out.

    Returns ``"ok"``, ``"error"`` (a SceneError) or ``"known-bug"``.
    """
    with tempfile.TemporaryDirectory() as tmp:
        path = write_scene(text, Path(tmp))
        try:
            scene = load_scene(path)
            for run in scene.runs:
                assume(_grids_ok(run.document))
                built = run.batches()  # as a run builds them (grass-field: 5, not 10,000)
                members = sorted(i for _, m in built for i in m)
                assert members == list(range(len(run.bodies)))  # each body in one batch
        except SceneError as err:
            assert str(err)
            event("SceneError")
            return "error"
        except Exception as exc:
            if known_bug(exc):
                event(f"known bug: {type(exc).__name__}")
                return "known-bug"
            raise
    event("loaded and built")
    return "ok"


def check_cli(text: str, capsys, steps: int = 1) -> int:
    """Run a scene text with ``ddbsc run``: exit 0, or 1/2 with one error line, no traceback."""
    with tempfile.TemporaryDirectory() as tmp:
        path = write_scene(text, Path(tmp))
        capsys.readouterr()
        try:
            code = main(["run", str(path), "-q", "--steps", str(steps), "-o", f"{tmp}/out"])
        except Exception as exc:
            if known_bug(exc):
                event(f"known bug: {type(exc).__name__}")
            assume(not known_bug(exc))
            raise
        out, err = capsys.readouterr()
    event(f"exit code {code}")
    assert "Traceback" not in err and "Traceback" not in out
    assert code in (0, 1, 2), code
    if code:
        lines = err.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("ddbsc: error: "), err
    return code


# -- strategies for malformed scene text and documents -----------------------------------------
TOML_NOISE = st.text(alphabet="[]{}=,.\"'#\n \t-+_0123456789.einfatrux", min_size=1, max_size=8)


@st.composite
def garbled_texts(draw):
    """A built-in scene file, truncated, with slices deleted, noise inserted or lines moved."""
    text = BUILTIN_TEXT[draw(st.sampled_from(NAMES))]
    for _ in range(draw(st.integers(1, 4))):
        op = draw(st.sampled_from(["truncate", "delete", "insert", "swap", "dup", "unicode"]))
        n = len(text)
        if op == "truncate":
            text = text[: draw(st.integers(0, n))]
        elif op == "delete" and n:
            i = draw(st.integers(0, n - 1))
            text = text[:i] + text[i + draw(st.integers(1, 20)) :]
        elif op == "insert":
            i = draw(st.integers(0, n))
            text = text[:i] + draw(TOML_NOISE) + text[i:]
        elif op == "unicode":
            i = draw(st.integers(0, n))
            text = text[:i] + draw(st.text(min_size=1, max_size=4)) + text[i:]
        elif op in ("swap", "dup"):
            lines = text.split("\n")
            i = draw(st.integers(0, len(lines) - 1))
            j = draw(st.integers(0, len(lines) - 1))
            if op == "swap":
                lines[i], lines[j] = lines[j], lines[i]
            else:
                lines.insert(j, lines[i])
            text = "\n".join(lines)
    return text


SPECIAL_NUMBERS = [
    math.nan,
    math.inf,
    -math.inf,
    0,
    0.0,
    -0.0,
    -1,
    -1.0,
    -1e-300,
    5e-324,
    1e-300,
    1e300,
    1.7e308,
    2**63 - 1,
    -(2**63),
]

scalars = st.one_of(
    st.sampled_from(SPECIAL_NUMBERS),
    st.floats(),
    st.integers(-(2**63), 2**63 - 1),
    st.booleans(),
    st.text(max_size=8),
    st.sampled_from(["", "abc", "1.0", "nan", "implicit", "explicit", "xyr", "fix_ends"]),
    st.dates(),
    st.times(),
)

#: Any TOML value: scalars, arrays and tables of them.
hostile_values = st.recursive(
    scalars,
    lambda children: st.one_of(
        st.lists(children, max_size=4),
        st.dictionaries(keys, children, max_size=3),
    ),
    max_leaves=10,
)


def _slots(node, out):
    """Every (container, key) of a parsed document, depth first."""
    if isinstance(node, dict):
        for key in list(node):
            out.append((node, key))
            _slots(node[key], out)
    elif isinstance(node, list):
        for i in range(len(node)):
            out.append((node, i))
            _slots(node[i], out)
    return out


def _retype(value):
    """The same content as another TOML type."""
    if isinstance(value, bool):
        return int(value)
    if isinstance(value, int | float):
        return str(value)
    if isinstance(value, str):
        return [value]
    if isinstance(value, list):
        return {str(i): v for i, v in enumerate(value)}
    if isinstance(value, dict):
        return list(value.values())
    return str(value)


@st.composite
def mutated_documents(draw, names=None):
    """A parsed built-in scene after one to three hostile mutations."""
    name = draw(st.sampled_from(names or NAMES))
    doc = copy.deepcopy(BUILTIN_DOC[name])
    for _ in range(draw(st.integers(1, 3))):
        slots = _slots(doc, [])
        op = draw(st.sampled_from(["delete", "replace", "add", "number", "retype", "top"]))
        if op == "top":
            key = draw(st.sampled_from(sorted(doc) + ["bogus", "curves", "sweep"]))
            doc[key] = draw(hostile_values)
            continue
        if not slots:
            break
        node, key = draw(st.sampled_from(slots))
        if op == "delete":
            del node[key]
        elif op == "replace":
            node[key] = draw(hostile_values)
        elif op == "add":
            if isinstance(node, dict):
                node[draw(keys.filter(bool))] = draw(hostile_values)
            else:
                node.append(draw(hostile_values))
        elif op == "number":
            value = node[key]
            special = draw(st.sampled_from(SPECIAL_NUMBERS))
            if isinstance(value, int | float) and not isinstance(value, bool):
                node[key] = draw(st.sampled_from([special, -value, value * 1e300, 0 * value]))
            else:
                node[key] = special
        elif op == "retype":
            node[key] = _retype(node[key])
    return doc


# -- property tests: the loader ----------------------------------------------------------------
@MANY
@given(garbled_texts())
def test_garbled_scene_text_gives_scene_error(text):
    check_loader(text)


@MANY
@given(mutated_documents())
def test_mutated_scene_documents_give_scene_error(doc):
    check_loader(dumps(doc))


def _allowed_keys(section: str) -> set[str]:
    if section == "root":
        return set(SCENE)
    if section == "curves.0":
        return set(CURVE)
    return set(SCENE[section].table)


@FAST
@given(
    name=st.sampled_from(CURVE_NAMES),
    section=st.sampled_from(["scene", "material", "simulation", "output", "curves.0", "root"]),
    key=keys.filter(bool),
    value=hostile_values,
)
def test_unknown_keys_are_named(name, section, key, value):
    assume(key not in _allowed_keys(section))
    doc = copy.deepcopy(BUILTIN_DOC[name])
    if section == "root":
        node = doc
    elif section == "curves.0":
        node = doc["curves"][0]
    else:
        node = doc.setdefault(section, {})
    node[key] = value
    with pytest.raises(SceneError, match="unknown key"):
        load_scene_text(dumps(doc))


@FAST
@given(
    name=st.sampled_from(CURVE_NAMES),
    path=st.sampled_from(
        [
            ("curves",),
            ("curves", 0, "disks"),
            ("constraints", 0, "type"),
            ("forces", 0, "type"),
        ]
    ),
)
def test_missing_required_keys_give_scene_error(name, path):
    doc = copy.deepcopy(BUILTIN_DOC[name])
    node = doc
    try:
        for part in path[:-1]:
            node = node[part]
        del node[path[-1]]
    except (KeyError, IndexError):
        assume(False)
    with pytest.raises(SceneError, match="missing"):
        load_scene_text(dumps(doc))


def load_scene_text(text: str):
    with tempfile.TemporaryDirectory() as tmp:
        scene = load_scene(write_scene(text, Path(tmp)))
        for run in scene.runs:
            run.batches()
        return scene


WRONG_FOR_NUMBER = st.one_of(
    st.text(max_size=5),
    st.booleans(),
    st.lists(st.floats(), max_size=3),
    st.dictionaries(st.text(max_size=3), st.integers(), max_size=2),
    st.dates(),
)


@FAST
@given(
    name=st.sampled_from(CURVE_NAMES),
    where=st.sampled_from(
        [
            ("simulation", "dt"),
            ("material", "mu"),
            ("material", "gamma"),
            ("output", "every"),
            ("curves", 0, "degree"),
        ]
    ),
    value=WRONG_FOR_NUMBER,
)
def test_wrong_types_for_numbers_give_scene_error(name, where, value):
    doc = copy.deepcopy(BUILTIN_DOC[name])
    node = doc
    for part in where[:-1]:
        node = node.setdefault(part, {}) if isinstance(node, dict) else node[part]
    if where[-1] in ("mu", "gamma") and isinstance(value, dict):
        value = {"bogus": 1} | value  # a density table needs along_u; this one never works
    node[where[-1]] = value
    with pytest.raises(SceneError):
        load_scene_text(dumps(doc))


@FAST
@given(
    name=st.sampled_from(NAMES),
    value=st.one_of(
        st.floats(max_value=0.0),
        st.just(math.nan),
        st.just(math.inf),
        st.integers(min_value=-(2**63), max_value=0),
    ),
)
def test_dt_not_positive_finite_gives_scene_error(name, value):
    doc = copy.deepcopy(BUILTIN_DOC[name])
    doc.setdefault("simulation", {})["dt"] = value
    with pytest.raises(SceneError, match="simulation.dt"):
        load_scene_text(dumps(doc))


@FAST
@given(
    name=st.sampled_from(CURVE_NAMES),
    disk=st.integers(0, 7),
    radius=st.one_of(
        st.floats(max_value=0.0),
        st.integers(min_value=-(2**63), max_value=0),
        st.sampled_from([math.nan, math.inf, -math.inf]),
    ),
)
def test_radius_not_positive_finite_gives_scene_error(name, disk, radius):
    doc = copy.deepcopy(BUILTIN_DOC[name])
    disks = doc["curves"][0]["disks"]
    disks[disk % len(disks)][2] = radius
    with pytest.raises(SceneError, match=r"curves\[0\]"):
        load_scene_text(dumps(doc))


@FAST
@given(name=st.sampled_from(CURVE_NAMES), jump=st.floats(1.01, 50.0))
def test_radius_faster_than_skeleton_gives_scene_error(name, jump):
    """Two neighbouring end disks whose radius difference exceeds their distance."""
    doc = copy.deepcopy(BUILTIN_DOC[name])
    disks = doc["curves"][0]["disks"]
    x0, y0, r0 = disks[0]
    x1, y1, _ = disks[1]
    disks[1][2] = r0 + jump * math.hypot(x1 - x0, y1 - y0)
    with pytest.raises(SceneError, match="envelope|tangent"):
        load_scene_text(dumps(doc))


@FAST
@given(name=st.sampled_from(CURVE_NAMES), keep=st.integers(0, 12), degree=st.integers(1, 12))
def test_too_few_disks_for_the_degree_gives_scene_error(name, keep, degree):
    doc = copy.deepcopy(BUILTIN_DOC[name])
    curve = doc["curves"][0]
    assume(keep <= degree)
    curve["disks"] = curve["disks"][:keep]
    curve["degree"] = degree
    with pytest.raises(SceneError, match=r"curves\[0\]"):
        load_scene_text(dumps(doc))


@FAST
@given(
    name=st.sampled_from(CURVE_NAMES),
    knots=st.one_of(
        st.lists(st.floats(), max_size=14),
        st.lists(st.integers(-3, 3), min_size=8, max_size=14),
        st.lists(st.text(max_size=2), max_size=4),
    ),
)
def test_bad_knot_vectors_give_scene_error_or_a_valid_curve(name, knots):
    doc = copy.deepcopy(BUILTIN_DOC[name])
    doc["curves"][0]["knots"] = knots
    try:
        scene = load_scene_text(dumps(doc))
    except SceneError:
        return
    curve = scene.runs[0].bodies[0].curve
    assert np.all(np.diff(curve.knots) >= 0) and curve.knots[-1] > curve.knots[0]


@pytest.mark.parametrize("name", CURVE_NAMES)
@pytest.mark.parametrize(
    "curves", [[], [{}], [{"disks": []}], [{"disks": [[]]}], {"disks": [[0, 0, 1]]}]
)
def test_empty_curves_give_scene_error(name, curves):
    doc = copy.deepcopy(BUILTIN_DOC[name])
    doc["curves"] = curves
    with pytest.raises(SceneError, match="curves"):
        load_scene_text(dumps(doc))


CONTRADICTIONS = [
    [{"type": "fix_ends"}, {"type": "fix_ends"}],
    [{"type": "constant_radii"}, {"type": "constant_radii"}],
    [
        {"type": "fix_disks", "disks": list(range(-1, 0))},
        {"type": "fix_ends", "coords": "xyr"},
        {"type": "fix_disks", "disks": [0]},
    ],
    [{"type": "fix_disks", "disks": list(range(20))}],
    [{"type": "fix_disks", "disks": [0, 0]}],
    [{"type": "pin_point", "u": 0.0, "position": [1e6, 1e6]}, {"type": "fix_ends"}],
]


@pytest.mark.parametrize("name", NAMES)
@pytest.mark.parametrize("constraints", CONTRADICTIONS, ids=range(len(CONTRADICTIONS)))
def test_contradictory_scene_constraints_give_scene_error(name, constraints):
    doc = copy.deepcopy(BUILTIN_DOC[name])
    doc["constraints"] = constraints
    with pytest.raises(SceneError):
        load_scene_text(dumps(doc))


@FAST
@given(name=st.sampled_from(CURVE_NAMES), data=st.data())
def test_constraints_that_fix_everything_give_scene_error(name, data):
    doc = copy.deepcopy(BUILTIN_DOC[name])
    for curve in doc["curves"]:
        curve.pop("constraints", None)
    n = len(doc["curves"][0]["disks"])
    order = data.draw(st.permutations(list(range(n))))
    split = data.draw(st.integers(0, n))
    doc["constraints"] = [
        c
        for c in (
            {"type": "fix_disks", "disks": order[:split]},
            {"type": "fix_disks", "disks": order[split:]},
        )
        if c["disks"]
    ]
    with pytest.raises(SceneError, match="no free coordinate"):
        load_scene_text(dumps(doc))


@FAST
@given(
    name=st.sampled_from(CURVE_NAMES),
    rows=st.integers(1, 4),
    data=st.data(),
)
def test_linear_scene_constraints_are_checked(name, rows, data):
    """Random (often dependent or contradictory) linear equations: SceneError or a run."""
    doc = copy.deepcopy(BUILTIN_DOC[name])
    n = len(doc["curves"][0]["disks"])
    row = st.lists(st.integers(-2, 2), min_size=3 * n, max_size=3 * n)
    a = data.draw(st.lists(row, min_size=rows, max_size=rows))
    if data.draw(st.booleans()):
        a.append([2 * x for x in a[0]])  # dependent
    b = data.draw(st.lists(st.integers(-1000, 1000), min_size=len(a), max_size=len(a)))
    doc.setdefault("constraints", []).append({"type": "linear", "A": a, "b": b})
    check_loader(dumps(doc))


@FAST
@given(
    name=st.sampled_from(NAMES),
    which=st.sampled_from(["simulation", "output"]),
    grid=st.lists(st.integers(-5, 4), min_size=2, max_size=2)
    | st.lists(st.integers(5, 9), max_size=1),
)
def test_grid_too_small_for_the_stencils_gives_scene_error(name, which, grid):
    doc = copy.deepcopy(BUILTIN_DOC[name])
    doc.setdefault(which, {})["grid"] = grid
    if which == "output" and len(grid) == 2 and min(grid) >= 3:
        return  # an export grid of 3 or 4 nodes is fine
    with pytest.raises(SceneError, match="grid"):
        load_scene_text(dumps(doc))


@FAST
@given(
    name=st.sampled_from(NAMES),
    sweep=st.dictionaries(
        st.one_of(
            st.sampled_from(
                [
                    "material.alpha",
                    "simulation.dt",
                    "curves.0.degree",
                    "curves.9.degree",
                    "simulation.dt.x",
                    "material..mu",
                    "",
                    "output.every",
                    "curves.0.disks.0.2",
                ]
            ),
            keys,
        ),
        st.one_of(st.lists(hostile_values, max_size=3), hostile_values),
        max_size=3,
    ),
)
def test_hostile_sweeps_give_scene_error(name, sweep):
    doc = copy.deepcopy(BUILTIN_DOC[name])
    doc["sweep"] = sweep
    check_loader(dumps(doc))


@FAST
@given(
    name=st.sampled_from(LOADABLE_NAMES),
    overrides=st.dictionaries(
        st.one_of(
            st.sampled_from(
                [
                    "simulation.dt",
                    "simulation.steps",
                    "output.every",
                    "curves.0.degree",
                    "curves.0.disks.1",
                    "curves.7.name",
                    "material.mu",
                    "simulation.grid",
                    "scene",
                    "curves",
                    "simulation.dt.x",
                    "constraints.0.type",
                    "x..y",
                    ".",
                ]
            ),
            keys,
        ),
        hostile_values,
        max_size=3,
    ),
)
def test_hostile_overrides_give_scene_error(name, overrides):
    """``load_scene(name, overrides)``, as ``ddbsc run --dt/--steps/--every`` uses it."""
    assume(_grids_ok(overrides.get("simulation.grid")) and _grids_ok(list(overrides.values())))
    try:
        scene = load_scene(name, overrides)
        for run in scene.runs:
            assume(_grids_ok(run.document))
            run.batches()
    except SceneError as err:
        assert str(err)
        event("SceneError")
        return
    except Exception as exc:
        if known_bug(exc):
            event(f"known bug: {type(exc).__name__}")
            assume(False)
        raise
    event("loaded and built")


# -- property tests: the command line --------------------------------------------------------
@CLI
@given(text=st.one_of(garbled_texts(), mutated_documents().map(dumps)))
def test_cli_on_hostile_scenes_exits_cleanly(text, capsys):
    check_cli(text, capsys)


@CLI
@given(
    steps=st.one_of(st.integers(-3, 0), st.sampled_from(["x", "1.5", "", "nan"])),
    dt=st.one_of(st.floats(max_value=0.0), st.sampled_from(["nan", "inf", "-inf", "x", ""])),
    which=st.sampled_from(["steps", "dt", "every"]),
)
def test_cli_bad_numbers_exit_2(steps, dt, which, capsys):
    value = {"steps": steps, "dt": dt, "every": steps}[which]
    with tempfile.TemporaryDirectory() as tmp:
        args = ["run", "experiment-1", "-q", "-o", tmp, f"--{which}={value}"]
        if which != "steps":
            args += ["--steps", "1"]
        capsys.readouterr()
        code = main(args)
        out, err = capsys.readouterr()
    assert code == 2
    assert "Traceback" not in err
    assert err.strip().splitlines()[-1].startswith(("ddbsc: error: ", "ddbsc run: error: "))


@pytest.mark.parametrize(
    "args",
    [
        ["run", "no-such-scene"],
        ["run", "no-such-file.toml"],
        ["run", "."],
        ["render", "no-such-folder"],
    ],
)
def test_cli_missing_inputs_exit_2(args, capsys):
    assert main(args) == 2
    _, err = capsys.readouterr()
    assert "Traceback" not in err
    assert len(err.strip().splitlines()) == 1 and err.startswith("ddbsc: error: ")


# -- property tests: the constructors ----------------------------------------------------------
finite_floats = st.floats(-1e6, 1e6, allow_nan=False, allow_infinity=False)
any_floats = st.floats()

numeric_arrays = hnp.arrays(
    dtype=st.sampled_from([np.float64, np.int64, np.float32, np.bool_]),
    shape=hnp.array_shapes(min_dims=0, max_dims=3, min_side=0, max_side=7),
    elements=None,
)
numeric_disks = st.one_of(
    numeric_arrays,
    st.lists(st.lists(any_floats, min_size=3, max_size=3), max_size=9),
    st.lists(st.lists(finite_floats, min_size=3, max_size=3), max_size=9),
    st.lists(st.tuples(finite_floats, finite_floats, st.floats(-1, 1)), max_size=9),
)
numeric_degrees = st.one_of(st.integers(-3, 10), st.floats(-3, 10), st.booleans())
numeric_knots = st.one_of(
    st.none(),
    st.lists(any_floats, max_size=16),
    st.lists(st.integers(-2, 3), max_size=16).map(sorted),
    hnp.arrays(np.float64, hnp.array_shapes(min_dims=0, max_dims=2, max_side=12)),
)


@MANY
@given(disks=numeric_disks, degree=numeric_degrees, knots=numeric_knots)
def test_disk_bspline_on_numeric_garbage_raises_curve_error(disks, degree, knots):
    try:
        curve = DiskBSpline(disks, degree, knots)
    except CurveError as err:
        assert str(err)
        return
    # Accepted: then it must really be a curve.
    assert curve.n_disks >= curve.degree + 1
    assert np.all(np.isfinite(curve.disks)) and np.all(curve.disks[:, 2] > 0)
    assert np.all(np.diff(curve.knots) >= 0) and curve.knots[-1] > curve.knots[0]
    assert np.all(np.isfinite(curve.evaluate(np.linspace(*curve.domain, 7), 1.0)))


@FAST
@given(
    degree=st.integers(1, 6),
    n=st.integers(0, 6),
    disks=st.lists(st.tuples(finite_floats, finite_floats, st.floats(0.1, 5)), max_size=6),
)
def test_too_few_disks_raise_curve_error(degree, n, disks):
    disks = disks[: min(n, degree)]
    with pytest.raises(CurveError):
        DiskBSpline(np.array(disks, dtype=float).reshape(-1, 3), degree)


@FAST
@given(
    curve=valid_curves(), disk=st.integers(0, 12), r=st.floats(max_value=0.0) | st.just(math.nan)
)
def test_non_positive_radius_raises_curve_error(curve, disk, r):
    disks = np.array(curve.disks)
    disks[disk % curve.n_disks, 2] = r
    with pytest.raises(CurveError, match="radius|non-finite"):
        DiskBSpline(disks, curve.degree, curve.knots)


@FAST
@given(curve=valid_curves(), factor=st.floats(1.001, 1e3))
def test_lost_envelope_at_the_start_raises_curve_error(curve, factor):
    """|r1 - r0| >= |P1 - P0| makes |r'(u0)| >= |c'(u0)| at the clamped start."""
    disks = np.array(curve.disks)
    disks[1, 2] = disks[0, 2] + factor * np.hypot(*(disks[1, :2] - disks[0, :2]))
    with pytest.raises(CurveError, match="envelope|tangent"):
        DiskBSpline(disks, curve.degree, curve.knots)


@FAST
@given(curve=valid_curves(), data=st.data())
def test_bad_knot_vectors_raise_curve_error(curve, data):
    knots = np.array(curve.knots)
    kind = data.draw(st.sampled_from(["short", "long", "decrease", "unclamp", "nan", "repeat"]))
    k = curve.degree
    if kind == "short":
        knots = knots[: data.draw(st.integers(0, knots.size - 1))]
    elif kind == "long":
        knots = np.append(knots, knots[-1])
    elif kind == "decrease":
        i = data.draw(st.integers(1, knots.size - 1))
        assume(knots[i - 1] < knots[-1])
        knots[i] = knots[i - 1] - data.draw(st.floats(1e-9, 10))
    elif kind == "unclamp":
        knots[0] -= data.draw(st.floats(1e-6, 1.0))
    elif kind == "nan":
        knots[data.draw(st.integers(0, knots.size - 1))] = data.draw(
            st.sampled_from([math.nan, math.inf, -math.inf])
        )
    else:
        assume(curve.n_disks > k + 1)
        knots[1 : knots.size - 1] = knots[k + 1]  # the interior knots all collapse
    with pytest.raises(CurveError):
        DiskBSpline(curve.disks, k, knots)


@pytest.mark.parametrize("disks", [[], [[]], np.zeros((0, 3)), np.zeros((0,)), None, [[0, 0]]])
def test_empty_curves_raise_curve_error(disks):
    with pytest.raises(CurveError):
        DiskBSpline(disks)


density_values = st.one_of(
    st.floats(),
    st.integers(-(2**64), 2**64),
    st.booleans(),
    st.none(),
    st.text(max_size=5),
    st.complex_numbers(),
    hnp.arrays(np.float64, hnp.array_shapes(min_dims=1, max_dims=3, max_side=5)),
    st.dictionaries(st.text(max_size=2), st.integers(), max_size=2),
)
density_groups = st.one_of(
    density_values,
    st.lists(density_values, max_size=4),
    st.tuples(density_values, density_values),
    st.tuples(density_values, density_values, density_values),
)


@MANY
@given(mu=density_values, gamma=density_values, alpha=density_groups, beta=density_groups)
def test_material_on_garbage_raises_material_error(mu, gamma, alpha, beta):
    try:
        material = Material(mu, gamma, alpha, beta)
    except MaterialError as err:
        assert str(err)
        return
    for name in ddbsc.material.DENSITIES:
        value = np.asarray(getattr(material, name), dtype=float)
        assert np.all(np.isfinite(value)) and np.all(value >= 0)


@FAST
@given(
    dt=st.one_of(
        st.floats(max_value=0.0),
        st.sampled_from([math.nan, math.inf, -math.inf]),
        st.integers(max_value=0),
        st.text(max_size=4),
        st.none(),
        st.lists(st.floats(0.001, 0.1), max_size=2),
    )
)
def test_simulation_with_bad_dt_raises_parameter_error(dt):
    """A ParameterError: a DDBSCError and a ValueError (a plain ValueError before d7abc0c)."""
    curve = DiskBSpline([[0, 0, 0.1], [1, 0, 0.1], [2, 0, 0.1], [3, 0, 0.1]])
    with pytest.raises(ParameterError, match="dt"):
        Simulation(curve, Material(1, 1, 1, 1), dt=dt, grid=(9, 5))


def _constraint(draw, curve):
    n = curve.n_disks
    kind = draw(st.sampled_from(["disks", "ends", "radii", "middle", "pin", "linear"]))
    coords = draw(st.sampled_from(["x", "y", "r", "xy", "xr", "yr", "xyr", "ry"]))
    if kind == "disks":
        disks = draw(
            st.lists(st.integers(-n, n - 1), min_size=1, max_size=n, unique_by=lambda i: i % n)
        )
        values = None
        if draw(st.booleans()):
            values = draw(hnp.arrays(np.float64, (len(disks), len(coords)), elements=finite_floats))
        return FixDisks(disks, coords, values)
    if kind == "ends":
        return FixEnds(coords)
    if kind == "radii":
        return ConstantRadii()
    if kind == "middle":
        return FixMiddle(coords)
    if kind == "pin":
        u = draw(st.floats(*curve.domain))
        position = draw(st.none() | st.tuples(finite_floats, finite_floats))
        return PinPoint(u, position)
    m = draw(st.integers(1, 4))
    a = draw(hnp.arrays(np.float64, (m, 3 * n), elements=st.integers(-2, 2).map(float)))
    if draw(st.booleans()):
        a[-1] = a[0] * draw(st.sampled_from([1.0, -2.0]))
    b = draw(hnp.arrays(np.float64, (m,), elements=st.integers(-100, 100).map(float)))
    return LinearConstraint(a, b)


@MANY
@given(curve=valid_curves(max_extra=4), data=st.data())
def test_reduce_random_constraint_sets(curve, data):
    """ConstraintError, or a reduction whose every point satisfies all the constraints."""
    constraints = [_constraint(data.draw, curve) for _ in range(data.draw(st.integers(1, 5)))]
    try:
        red = reduce(constraints, curve)
    except ConstraintError as err:
        assert str(err)
        return
    assert red.free >= 1
    rng = np.random.default_rng(data.draw(st.integers(0, 2**32 - 1)))
    q = rng.normal(size=red.free) * 10
    p = red.expand(q)
    scale = max(1.0, np.abs(p).max(), np.abs(red.b).max(initial=0.0))
    assert np.abs(red.residual(p)).max(initial=0.0) <= 1e-8 * scale * max(1, red.A.shape[0])


densities = st.one_of(st.just(0.0), st.floats(0.0, 1e3), st.floats(0.0, 1e12))


@FAST
@given(
    curve=valid_curves(max_extra=3),
    mu=st.floats(1e-6, 1e12),
    gamma=densities,
    alpha=densities,
    beta=densities,
    scheme=st.sampled_from(["implicit", "explicit"]),
    inertia=st.sampled_from(["consistent", "paper"]),
    dt=st.floats(1e-6, 10.0),
    g=st.tuples(st.floats(-1e12, 1e12), st.floats(-1e12, 1e12)),
    data=st.data(),
)
def test_simulation_of_hostile_parameters_fails_only_with_simulation_error(
    curve, mu, gamma, alpha, beta, scheme, inertia, dt, g, data
):
    """Valid but extreme parameters: the constructor accepts them or raises a DDBSCError
    (constraint values can make the initial curve impossible); then every step is finite, or
    a SimulationError stops the run."""
    constraints = [_constraint(data.draw, curve) for _ in range(data.draw(st.integers(0, 2)))]
    try:
        reduce(constraints, curve)
    except ConstraintError:
        constraints = []
    try:
        try:
            sim = Simulation(
                curve,
                Material(mu, gamma, alpha, beta),
                constraints=constraints,
                forces=[ddbsc.Gravity(list(g))],
                scheme=scheme,
                inertia=inertia,
                dt=dt,
                grid=(9, 5),
            )
        except DDBSCError as err:
            assert str(err)
            event(f"constructor: {type(err).__name__}")
            return
        for state in sim.run(3):
            assert np.all(np.isfinite(state.p)) and np.all(state.p[2::3] > 0)
            assert np.isfinite(state.kinetic) and np.isfinite(state.potential)
    except ddbsc.SimulationError as err:
        assert str(err)
        event("SimulationError")
        return
    except Exception as exc:
        if known_bug(exc):
            event(f"known bug: {type(exc).__name__}")
            assume(False)
        raise
    event("3 steps")


@FAST
@given(curve=valid_curves(max_extra=4), coords=st.sampled_from(["xyr", "rxy", "yrx"]))
def test_reduce_fixing_everything_raises_constraint_error(curve, coords):
    n = curve.n_disks
    with pytest.raises(ConstraintError, match="no free coordinate"):
        reduce(
            [FixEnds(coords), FixDisks(list(range(1, n - 1)) or [0], coords)]
            if n > 2
            else [FixDisks(list(range(n)), coords)],
            curve,
        )


# -- repeatability -----------------------------------------------------------------------------
def _run_states(name: str, steps: int):
    scene = load_scene(name, {"simulation.steps": steps})
    sims = scene.runs[0].simulations()
    out = []
    for _ in range(steps):
        out.append([sim.step() for sim in sims])
    return out


@pytest.mark.parametrize("name", LOADABLE_NAMES)
def test_the_same_scene_gives_bitwise_identical_numbers(name):
    first, second = _run_states(name, 4), _run_states(name, 4)
    for a_states, b_states in zip(first, second, strict=True):
        for a, b in zip(a_states, b_states, strict=True):
            assert a.p.tobytes() == b.p.tobytes()
            assert a.velocity.tobytes() == b.velocity.tobytes()
            assert (a.kinetic, a.potential, a.dissipated, a.work) == (
                b.kinetic,
                b.potential,
                b.dissipated,
                b.work,
            )


def test_the_runner_writes_identical_energies_twice(tmp_path):
    from ddbsc.scenes import run_scene

    summaries = []
    for k in range(2):
        scene = load_scene("experiment-1", {"simulation.steps": 5})
        summaries.append(run_scene(scene, tmp_path / str(k), progress=False)[0])
    a, b = (json.loads((tmp_path / str(k) / "summary.json").read_text()) for k in range(2))
    assert a["final"] == b["final"]
    assert summaries[0]["final"] == summaries[1]["final"]
    csv = [(tmp_path / str(k) / "energies.csv").read_bytes() for k in range(2)]
    assert csv[0] == csv[1]


# -- bugs found: regression tests (and strict xfail reproducers for open ones) ----------
#: A fixed scene (experiment-1 as first committed), so that the reproducers below do not
#: depend on edits to the built-in files.
BASE_SCENE = """\
[scene]
name = "base"
description = "experiment-1 as first committed"

[material]
mu = 30
gamma = 10
alpha = 40
beta = 10

[simulation]
scheme = "implicit"
dt = 0.008
duration = 0.32

[output]
every = 2

[[curves]]
name = "stroke"
degree = 3
disks = [[100, 500, 30], [214, 500, 40], [329, 500, 48], [443, 500, 52],
         [557, 500, 52], [671, 500, 48], [786, 500, 40], [900, 500, 30]]

[[constraints]]
type = "fix_ends"
coords = "xy"

[[forces]]
type = "distributed"
value = [0, -1e5]
"""


def test_the_base_scene_loads_and_runs(capsys, tmp_path):
    scene = load_scene_text(BASE_SCENE)
    assert scene.runs[0].steps == 40
    assert check_cli(BASE_SCENE, capsys, steps=2) == 0


def _scene_with(replace: str, by: str) -> str:
    text = BASE_SCENE
    assert replace in text
    return text.replace(replace, by, 1)


ZERO_MATERIAL = "mu = 0\ngamma = 0\nalpha = 0\nbeta = 0"

#: Inputs that used to escape the loader or the command line with another exception (found by
#: the property tests above, fixed in ddbsc/scenes/ and ddbsc/cli.py): id, scene text, what
#: went wrong and where.
SCENE_REGRESSIONS = [
    (
        "type-is-an-array",
        _scene_with('type = "fix_ends"', 'type = ["fix_ends"]'),
        "TypeError unhashable type (scenes/schema.py:_validate_union)",
    ),
    (
        "type-is-a-table",
        _scene_with('type = "distributed"', "type = {a = 1}"),
        "TypeError unhashable type (scenes/schema.py:_validate_union)",
    ),
    (
        "no-simulation-table",
        _scene_with('[simulation]\nscheme = "implicit"\ndt = 0.008\nduration = 0.32\n', ""),
        "KeyError 'dt': the default {} of a missing table was not validated "
        "(scenes/schema.py:validate, scenes/loader.py:_build_run)",
    ),
    (
        "no-output-table",
        _scene_with("[output]\nevery = 2\n", ""),
        "KeyError 'every' (scenes/schema.py:validate, scenes/loader.py:_build_run)",
    ),
    (
        "duration-over-dt-overflows",
        _scene_with("dt = 0.008", "dt = 1e-300").replace("duration = 0.32", "duration = 1e10"),
        "OverflowError from math.ceil(inf) (scenes/loader.py:_build_run)",
    ),
    (
        "integer-beyond-float-range",
        _scene_with("dt = 0.008", "dt = 1" + "0" * 400),
        "OverflowError int too large to convert to float (scenes/schema.py:validate_value)",
    ),
    (
        "array-integer-beyond-float-range",
        _scene_with("[100, 500, 30]", "[100, 500, 1" + "0" * 400 + "]"),
        "OverflowError (scenes/schema.py:finite, math.isfinite of a huge int)",
    ),
    (
        "integer-with-5000-digits",
        _scene_with("dt = 0.008", "dt = " + "9" * 5000),
        "ValueError from tomllib's int conversion limit (scenes/loader.py:load_scene)",
    ),
    (
        "deeply-nested-array",
        _scene_with("every = 2", "every = 2\nx = " + "[" * 3000 + "]" * 3000),
        "RecursionError from tomllib (scenes/loader.py:load_scene)",
    ),
    (
        "all-zero-material-explicit",
        _scene_with("mu = 30\ngamma = 10\nalpha = 40\nbeta = 10", ZERO_MATERIAL).replace(
            'scheme = "implicit"', 'scheme = "explicit"'
        ),
        "RuntimeError Factor is exactly singular (integrators.solve via Simulation._start, "
        "not wrapped by scenes/loader.py:Run.simulations)",
    ),
    (
        "huge-grid",
        _scene_with("dt = 0.008", "dt = 0.008\ngrid = [1000000000, 21]"),
        "accepted by the schema, then exhausted memory in assembly.Grid.uniform "
        "(scenes/schema.py:_grid had no upper bound)",
    ),
]


@pytest.mark.parametrize(
    "text", [pytest.param(text, id=name) for name, text, _ in SCENE_REGRESSIONS]
)
def test_scene_regressions(text):
    """A SceneError, or (for inputs the fix accepts) a scene whose simulations build."""
    with tempfile.TemporaryDirectory() as tmp:
        scene = None
        try:
            scene = load_scene(write_scene(text, Path(tmp)))
        except SceneError as err:
            assert str(err)
            return
        assert all(_grids_ok(run.document) for run in scene.runs)
        try:
            for run in scene.runs:
                run.batches()
        except SceneError as err:
            assert str(err)


@pytest.mark.parametrize(
    "text", [pytest.param(text, id=name) for name, text, _ in SCENE_REGRESSIONS]
)
def test_cli_scene_regressions(text, capsys):
    check_cli(text, capsys)


def test_cli_key_with_a_line_break_gives_one_error_line(tmp_path, capsys):
    """Used to print a two-line error: keys were echoed raw (scenes/schema.py:join)."""
    path = write_scene(BASE_SCENE.replace("every = 2", 'every = 2\n"a\\nb" = 1'), tmp_path)
    assert main(["run", str(path), "-q", "--steps", "1", "-o", str(tmp_path / "out")]) == 2
    _, err = capsys.readouterr()
    assert len(err.strip().splitlines()) == 1, err


def test_scene_file_not_utf8_gives_scene_error(tmp_path):
    """Used to raise UnicodeDecodeError from tomllib.load (scenes/loader.py:load_scene)."""
    path = tmp_path / "latin1.toml"
    path.write_bytes(BASE_SCENE.replace("stroke", "tr\u00e8s").encode("latin-1"))
    with pytest.raises(SceneError):
        load_scene(path)


def test_cli_all_zero_material_exits_cleanly(tmp_path, capsys):
    """Used to end in a RuntimeError traceback (singular matrix in integrators.solve)."""
    text = _scene_with("mu = 30\ngamma = 10\nalpha = 40\nbeta = 10", ZERO_MATERIAL)
    path = write_scene(text.replace("value = [0, -1e5]", "value = [0, 0]"), tmp_path)
    code = main(["run", str(path), "-q", "--steps", "2", "-o", str(tmp_path / "out")])
    _, err = capsys.readouterr()
    assert code in (1, 2) and "Traceback" not in err and len(err.strip().splitlines()) == 1


@pytest.mark.parametrize("where", ["file/out", "file"])
def test_cli_output_folder_not_writable_exits_2(where, tmp_path, capsys):
    """Used to end in a NotADirectoryError/FileExistsError traceback (cli.py:cmd_run)."""
    (tmp_path / "file").write_text("not a folder")
    code = main(["run", "experiment-1", "-q", "--steps", "1", "-o", str(tmp_path / where)])
    _, err = capsys.readouterr()
    assert code == 2 and "Traceback" not in err and len(err.strip().splitlines()) == 1
    assert err.startswith("ddbsc: error: ")


#: Constructor inputs that used to raise another exception than CurveError (found by this file,
#: fixed in 8228fd7): ValueError/TypeError from np.array in curve.py:DiskBSpline.__init__ and
#: bspline.py:validate_knots, int() of a bad degree, and complex disks silently made real.
CURVE_REGRESSIONS = {
    "ragged-disks": ([[0, 0, 1], [1, 1]], 3, None),
    "string-disks": ([["a", 0, 1]] * 4, 3, None),
    "dict-disks": ({"x": 1}, 3, None),
    "complex-disks": (np.array([[0, 0, 1], [1, 1, 1], [2, 0, 1], [3, 1, 1]]) * (1 + 1j), 3, None),
    "string-degree": (np.ones((4, 3)), "abc", None),
    "None-degree": (np.ones((4, 3)), None, None),
    "nan-degree": (np.ones((4, 3)), math.nan, None),
    "inf-degree": (np.ones((4, 3)), math.inf, None),
    "string-knots": ([[0, 0, 1], [1, 1, 1], [2, 0, 1], [3, 1, 1]], 3, ["a"] * 8),
    "ragged-knots": ([[0, 0, 1], [1, 1, 1], [2, 0, 1], [3, 1, 1]], 3, [[0], [1, 2]]),
}


@pytest.mark.parametrize("args", list(CURVE_REGRESSIONS.values()), ids=list(CURVE_REGRESSIONS))
@pytest.mark.filterwarnings("ignore::numpy.exceptions.ComplexWarning")
def test_curve_regressions(args):
    disks, degree, knots = args
    with pytest.raises(CurveError):
        DiskBSpline(disks, degree, knots)


#: Densities that used to raise ValueError/OverflowError in material.py:_check_density (8228fd7).
MATERIAL_REGRESSIONS = {
    "grid-with-a-string": {"mu": [[1, "a"]]},
    "ragged-grid": {"mu": [[1, 2], [3]]},
    "int-beyond-float": {"mu": 10**400},
}


@pytest.mark.parametrize(
    "kwargs", list(MATERIAL_REGRESSIONS.values()), ids=list(MATERIAL_REGRESSIONS)
)
def test_material_regressions(kwargs):
    with pytest.raises(MaterialError):
        Material(**kwargs)


def test_all_zero_material_step_raises_ddbsc_error():
    """Used to raise RuntimeError Factor is exactly singular (integrators.solve; d7abc0c)."""
    curve = DiskBSpline([[0, 0, 0.1], [1, 0, 0.1], [2, 0, 0.1], [3, 0, 0.1]])
    sim = Simulation(curve, Material(0, 0, 0, 0), grid=(9, 5))
    with pytest.raises(DDBSCError):
        sim.step()


def test_huge_coordinates_raise_curve_error_or_evaluate_finitely():
    """Used to be accepted with evaluate() giving NaN: |c'|^2 overflowed in curve.py (8228fd7)."""
    disks = np.array([[0, 0, 0.1], [1, 1, 0.2], [2, 0, 0.2], [3, 1, 0.1]]) * 1e307
    try:
        curve = DiskBSpline(disks)
    except CurveError:
        return
    assert np.all(np.isfinite(curve.evaluate(np.linspace(0, 1, 5), 1.0)))


@pytest.mark.parametrize(
    "constraint",
    [
        FixDisks([0], "r", values=[[-1.0]]),
        FixDisks([1], "x", values=[[5.0]]),
        LinearConstraint([[0, 0, 1, 0, 0, 0, 0, 0, 0]], [1.0]),
    ],
    ids=["radius-fixed-negative", "disk-moved-onto-a-cusp", "linear-r0=-1"],
)
def test_constraints_that_break_the_initial_curve_raise_ddbsc_error(constraint):
    """The constructor refuses, naming what is wrong with the constrained curve (8228fd7; it
    used to accept it and fail at the first step with a singular system)."""
    curve = DiskBSpline([[0, 0, 0.5], [1, 0, 0.5], [2, 0, 0.5]], degree=2)
    with pytest.raises(DDBSCError, match="radius|tangent|envelope"):
        Simulation(curve, Material(1, 0, 0, 0), constraints=[constraint], dt=0.01)


def _damage(folder: Path, how: str) -> None:
    if how == "pvd-not-xml":
        (folder / "region.pvd").write_text("garbage")
    elif how == "vtu-not-vtk":
        (folder / "frame_0000_region.vtu").write_text("junk")
    elif how == "summary-not-json":
        (folder / "summary.json").write_text("{bad")
    elif how == "frame-deleted":
        (folder / "frame_0000_region.vtu").unlink()


#: Damaged output folders that used to end in a traceback from ``ddbsc render``, all in
#: render.py:load_run (found here): a ``.pvd`` that is not XML (ParseError from
#: export.read_pvd), a ``summary.json`` that is not JSON (JSONDecodeError), a deleted frame
#: (meshio.ReadError), fixed in 8b51c1a; a VTU that is not VTK (meshio printed its own lines
#: and called sys.exit(1)), fixed in b9387ce.
@pytest.mark.parametrize("how", ["pvd-not-xml", "vtu-not-vtk", "summary-not-json", "frame-deleted"])
def test_cli_render_of_a_damaged_output_folder_exits_2(how, tmp_path, capsys):
    out = tmp_path / "out"
    path = write_scene(BASE_SCENE, tmp_path)
    assert main(["run", str(path), "-q", "--steps", "2", "-o", str(out)]) == 0
    _damage(out, how)
    capsys.readouterr()
    code = main(["render", str(out)])
    _, err = capsys.readouterr()
    assert code == 2 and "Traceback" not in err, err
    assert len(err.strip().splitlines()) == 1 and err.startswith("ddbsc: error: "), err


@pytest.mark.parametrize("how", ["override", "sweep"])
def test_key_path_with_a_superscript_digit_gives_scene_error(how, tmp_path):
    """Used to raise ValueError: '\u00b2'.isdigit() but int('\u00b2') fails
    (scenes/loader.py:_set_path, fixed in 8b51c1a; found by the overrides test)."""
    if how == "override":
        with pytest.raises(SceneError):
            load_scene("experiment-1", {"curves.\u00b2.degree": 2})
    else:
        text = BASE_SCENE + '\n[sweep]\n"curves.\u00b2.degree" = [2]\n'
        with pytest.raises(SceneError):
            load_scene(write_scene(text, tmp_path))


def test_sweep_runs_get_distinct_folders(tmp_path):
    """Values 40 and 40.0 used to share the folder 'alpha=40' (loader._run_label; b9387ce)."""
    text = BASE_SCENE + '\n[sweep]\n"material.alpha" = [40, 40.0]\n'
    scene = load_scene(write_scene(text, tmp_path))
    assert len({run.label for run in scene.runs}) == len(scene.runs)


# -- resuming from a tampered checkpoint -------------------------------------------------------
RESUME_STEPS = 6


@pytest.fixture(scope="module")
def interrupted_run(tmp_path_factory):
    """A run of BASE_SCENE stopped (KeyboardInterrupt) after three frames, with its checkpoint."""
    from ddbsc.scenes import run_scene

    folder = tmp_path_factory.mktemp("interrupted")
    scene_file = write_scene(BASE_SCENE.replace("every = 2", "every = 1"), folder)
    frames = []

    def stop(frame):
        frames.append(frame)
        if len(frames) == 3:
            raise KeyboardInterrupt

    scene = load_scene(scene_file, {"simulation.steps": RESUME_STEPS})
    with pytest.raises(KeyboardInterrupt):
        run_scene(scene, folder / "out", progress=False, on_frame=stop)
    with np.load(folder / "out" / "checkpoint.npz") as data:
        contents = {key: data[key] for key in data.files}
    return scene_file, folder / "out", contents


def test_resuming_the_interrupted_run_completes(interrupted_run, tmp_path, capsys):
    import shutil

    scene_file, out, _ = interrupted_run
    shutil.copytree(out, tmp_path / "out")
    args = ["run", str(scene_file), "-q", "--steps", str(RESUME_STEPS)]
    assert main([*args, "--resume", str(tmp_path / "out")]) == 0


hostile_arrays = st.one_of(
    hnp.arrays(
        st.sampled_from([np.float64, np.int64, np.bool_, np.dtype("U3")]),
        hnp.array_shapes(min_dims=0, max_dims=2, min_side=0, max_side=30),
    ),
    st.sampled_from([np.array(math.nan), np.array(-1), np.array(10**6), np.array(2**62)]),
)


@st.composite
def tampered_checkpoints(draw, contents):
    out = dict(contents)
    for _ in range(draw(st.integers(1, 3))):
        # Keep the format and the scene hash most of the time, to get past the first checks.
        keys = (
            sorted(out)
            if draw(st.integers(0, 9)) == 0
            else sorted(set(out) - {"format", "scene_hash"})
        )
        key = draw(st.sampled_from(keys + ["bogus"]))
        op = draw(st.sampled_from(["delete", "replace", "poke", "resize"]))
        if op == "delete" and key in out:
            del out[key]
        elif op == "replace" or key not in out:
            out[key] = draw(hostile_arrays)
        elif op == "poke" and out[key].size and out[key].dtype.kind in "if":
            value = np.array(out[key], dtype=float).ravel()
            value[draw(st.integers(0, value.size - 1))] = draw(
                st.sampled_from([math.nan, math.inf, -1.0, 0.0, 1e300, -1e300])
            )
            out[key] = value.reshape(out[key].shape).astype(out[key].dtype)
        else:
            value = np.ravel(out[key])
            out[key] = value[: draw(st.integers(0, value.size))]
    return out


@CLI
@given(data=st.data())
def test_cli_resume_from_a_tampered_checkpoint_exits_cleanly(interrupted_run, data, capsys):
    """A damaged, truncated or tampered checkpoint: exit 0, or 1/2 with one error line."""
    import shutil

    scene_file, out, contents = interrupted_run
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp) / "out"
        shutil.copytree(out, folder)
        path = folder / "checkpoint.npz"
        how = data.draw(st.sampled_from(["arrays", "bytes", "truncate"]))
        if how == "arrays":
            with path.open("wb") as fh:
                np.savez(fh, **data.draw(tampered_checkpoints(contents)))
        elif how == "bytes":
            path.write_bytes(data.draw(st.binary(max_size=200)))
        else:
            raw = path.read_bytes()
            path.write_bytes(raw[: data.draw(st.integers(0, len(raw)))])
        capsys.readouterr()
        try:
            code = main(
                [
                    "run",
                    str(scene_file),
                    "-q",
                    "--steps",
                    str(RESUME_STEPS),
                    "--resume",
                    str(folder),
                ]
            )
        except Exception as exc:
            if known_bug(exc):
                event(f"known bug: {type(exc).__name__}")
            assume(not known_bug(exc))
            raise
        _, err = capsys.readouterr()
    event(f"exit code {code}")
    assert "Traceback" not in err
    assert code in (0, 1, 2)
    if code:
        lines = err.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("ddbsc: error: "), err


def _resume_with(interrupted_run, tmp_path, capsys, change) -> tuple[int, str, Path]:
    import shutil

    scene_file, out, contents = interrupted_run
    folder = tmp_path / "out"
    shutil.copytree(out, folder)
    contents = dict(contents)
    change(contents)
    with (folder / "checkpoint.npz").open("wb") as fh:
        np.savez(fh, **contents)
    capsys.readouterr()
    args = ["run", str(scene_file), "-q", "--steps", str(RESUME_STEPS), "--resume", str(folder)]
    code = main(args)
    return code, capsys.readouterr()[1], folder


def _set_scalar(index, value):
    def change(contents):
        scalars = np.array(contents["batch0.scalars"], dtype=float)
        scalars[index] = value
        contents["batch0.scalars"] = scalars

    return change


@pytest.mark.parametrize("value", [math.nan, math.inf], ids=["nan", "inf"])
def test_cli_resume_with_a_non_finite_step_exits_2(value, interrupted_run, tmp_path, capsys):
    """Used to escape as ValueError/OverflowError from int(step) in Simulation.restore (b9387ce;
    found by test_cli_resume_from_a_tampered_checkpoint_exits_cleanly)."""
    code, err, _ = _resume_with(interrupted_run, tmp_path, capsys, _set_scalar(0, value))
    assert code == 2 and len(err.strip().splitlines()) == 1


def _more_frames(contents):
    contents["frame_steps"] = np.arange(50)
    contents["frame_times"] = np.arange(50) * 0.008


def _short_energies(contents):
    # energies.csv holds the rows up to the interrupted run's last step, not 5 steps more
    contents["step"] = np.array(int(contents["step"]) + 5)


@pytest.mark.parametrize(
    "change",
    [_more_frames, _short_energies, _set_scalar(0, -5), _set_scalar(1, math.nan)],
    ids=["50-frames-listed-3-on-disk", "energies-shorter-than-steps", "step=-5", "time=nan"],
)
def test_cli_resume_rejects_an_inconsistent_checkpoint(change, interrupted_run, tmp_path, capsys):
    """Used to be accepted, writing frames that do not exist, a short energy history, negative
    or NaN steps and times (runner.read_checkpoint checked shapes only; b9387ce)."""
    code, err, _ = _resume_with(interrupted_run, tmp_path, capsys, change)
    assert code == 2 and err.startswith("ddbsc: error: "), (code, err)


def _two_dimensional(key):
    def change(contents):
        contents[key] = np.zeros((len(contents[key]), 2))

    return change


@pytest.mark.parametrize("key", ["frame_times", "frame_steps", "batch0.scalars"])
def test_cli_resume_with_two_dimensional_checkpoint_arrays_exits_2(
    key, interrupted_run, tmp_path, capsys
):
    """Used to escape as ValueError (runner._inconsistency, runner.write_checkpoint,
    Simulation.restore; fixed in cf8aa5c, found by the tampered-checkpoint test)."""
    code, err, _ = _resume_with(interrupted_run, tmp_path, capsys, _two_dimensional(key))
    assert code == 2 and len(err.strip().splitlines()) == 1, (code, err)


@pytest.mark.parametrize("bad", [None, 3, "abc", b"xy", 2.5])
def test_reduce_refuses_what_is_not_a_list_of_constraints(bad):
    """Used to be a bare TypeError ('NoneType' object is not iterable) for None or a number."""
    curve = DiskBSpline([[0, 0, 0.1], [1, 1, 0.1], [2, 1, 0.1], [3, 0, 0.1]])
    with pytest.raises(ConstraintError, match="constraints must be a Constraint or an iterable"):
        reduce(bad, curve)
