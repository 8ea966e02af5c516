"""The scene file schema, declared as data, and the one function that checks a document.

A table is a dict ``key -> Field``. A field says which TOML types it accepts, whether it is
required, its default, and an optional ``check`` returning an error text (or ``None``), with
its doc and unit for the scene reference. Tables told apart by a ``type`` key are
:class:`Union` s of the types registered for their kind in :mod:`ddbsc.scenes.registry`
(forces, constraints, time profiles), each declared next to its engine class. Every error
names the key path, e.g. ``curves[1].forces[0].profile.frequency``.

Only the standard library is imported here: the engine modules use these fields and checks
to declare their scene types.
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from . import registry
from .gridspec import SPELLINGS, grid_problem

Check = Callable[[Any], str | None]


class SchemaError(Exception):
    """A document that does not fit the schema; ``path`` is the dotted key path."""

    def __init__(self, path: str, message: str):
        super().__init__(f"{path}: {message}" if path else message)
        self.path = path
        self.message = message


@dataclass(frozen=True)
class Field:
    """One key of a table.

    Parameters
    ----------
    kind : str
        ``"number"``, ``"int"``, ``"str"``, ``"bool"``, ``"list"``, ``"table"``, ``"tables"``
        (array of tables), ``"density"`` (number or ``{along_u, u}`` table), ``"grid"`` (an
        array ``[nu, nv]`` or a grid spelling, :mod:`ddbsc.scenes.gridspec`) or ``"any"``.
    required : bool
    default : object
    check : callable, optional
        ``check(value) -> message or None`` after the type check.
    table : dict or Union, optional
        Schema of a ``"table"`` value or of each entry of ``"tables"``.
    doc : str
        What the key means, for the scene reference.
    count : int
        For ``"density"``: also accept a list of ``count`` densities (``alpha``, ``beta``).
    unit : str
        Its unit where it has one (``"s"``, ``"Hz"``, ``"rad"``); lengths, masses and forces
        are in the scene's own units.
    hint : str
        What the message of a missing required key says to give (default: the accepted
        type, e.g. ``a number``).
    """

    kind: str
    required: bool = False
    default: Any = None
    check: Check | None = None
    table: dict | Union | None = None
    doc: str = ""
    count: int = 1
    unit: str = ""
    hint: str = ""


@dataclass(frozen=True)
class Union:
    """Tables told apart by their ``type`` key: one per type of ``kind`` in the registry.

    ``variants[type]`` is each registered type's schema, in registration order.
    """

    kind: str

    @property
    def variants(self) -> dict[str, dict]:
        return {name: dict(entry.fields) for name, entry in registry.types(self.kind).items()}


# -- checks -------------------------------------------------------------------------------
def _is_number(x) -> bool:
    return isinstance(x, int | float) and not isinstance(x, bool)


def _finite(x) -> bool:
    try:
        return math.isfinite(float(x))
    except OverflowError:  # a TOML integer beyond the float range
        return False


def _show(x) -> str:
    text = repr(x)
    return text if len(text) <= 40 else text[:37] + "..."


def described(check: Check, text: str, **json_schema) -> Check:
    """Attach what ``check`` accepts, for the scene reference and the JSON Schema.

    ``check.text`` is a short phrase (``"> 0"``), ``check.json_schema`` the JSON Schema
    keywords it implies (``{"exclusiveMinimum": 0}``). Returns ``check``.
    """
    check.text = text
    check.json_schema = json_schema
    return check


def positive(x) -> str | None:
    return None if _finite(x) and x > 0 else f"must be > 0, got {_show(x)}"


def nonnegative(x) -> str | None:
    return None if _finite(x) and x >= 0 else f"must be >= 0, got {_show(x)}"


def finite(x) -> str | None:
    return None if _finite(x) else f"must be finite, got {_show(x)}"


described(positive, "> 0", exclusiveMinimum=0)
described(nonnegative, ">= 0", minimum=0)
described(finite, "finite")


def one_of(*choices: str) -> Check:
    def check(x):
        return (
            None if x in choices else f"must be one of {', '.join(map(repr, choices))}, got {x!r}"
        )

    return described(check, "one of " + ", ".join(f"`{c}`" for c in choices), enum=list(choices))


def numbers(length: int | None = None, min_length: int = 1, each: Check | None = None) -> Check:
    """Check a list of numbers (optionally of fixed length, each passing ``each``)."""

    def check(x):
        if not all(_is_number(a) for a in x):
            return f"must be a list of numbers, got {x!r}"
        if length is not None and len(x) != length:
            return f"must have {length} numbers, got {len(x)}"
        if len(x) < min_length:
            return f"must have at least {min_length} numbers, got {len(x)}"
        for i, a in enumerate(x):
            msg = (each or finite)(a)
            if msg:
                return f"entry {i} {msg}"
        return None

    count = f"{length}" if length is not None else f"{min_length} or more"
    items = {"type": "number"} | getattr(each, "json_schema", {})
    sizes = {"minItems": length or min_length} | ({"maxItems": length} if length else {})
    sign = f", each {each.text}" if each is not None and hasattr(each, "text") else ""
    return described(check, f"{count} numbers{sign}", items=items, **sizes)


def matrix(columns: int | None = None) -> Check:
    """Check a non-empty list of equal-length lists of finite numbers."""

    def check(x):
        if not x or not all(isinstance(row, list) for row in x):
            return "must be a non-empty list of rows (lists of numbers)"
        width = columns if columns is not None else len(x[0])
        for i, row in enumerate(x):
            msg = numbers(width)(row)
            if msg:
                return f"row {i} {msg}"
        return None

    row = {"type": "array", "items": {"type": "number"}, "minItems": 1}
    if columns is not None:
        row |= {"minItems": columns, "maxItems": columns}
    text = f"rows of {columns} numbers" if columns is not None else "rows of equal length"
    return described(check, text, items=row, minItems=1)


# -- validation -----------------------------------------------------------------------------
_TYPES: dict[str, Callable[[Any], bool]] = {
    "number": _is_number,
    "int": lambda x: isinstance(x, int) and not isinstance(x, bool),
    "str": lambda x: isinstance(x, str),
    "bool": lambda x: isinstance(x, bool),
    "list": lambda x: isinstance(x, list),
    "table": lambda x: isinstance(x, dict),
    "tables": lambda x: isinstance(x, list) and all(isinstance(a, dict) for a in x),
    "density": lambda x: _is_number(x) or isinstance(x, dict),
    "grid": lambda x: isinstance(x, list | str),
    "any": lambda x: True,
}

_NAMES = {
    "number": "a number",
    "int": "an integer",
    "str": "a string",
    "bool": "true or false",
    "list": "an array",
    "table": "a table",
    "tables": "an array of tables",
    "density": "a number or a table {along_u = [...], u = [...]}",
    "grid": f"[nu, nv] or one of {SPELLINGS}",
    "any": "anything",
}


def _toml_type(x) -> str:
    names = {bool: "boolean", int: "integer", float: "float", str: "string", list: "array"}
    return "table" if isinstance(x, dict) else names.get(type(x), type(x).__name__)


def quote(key: str) -> str:
    """A key as it is written in TOML: bare if it can be, else quoted (one line, always)."""
    if re.fullmatch(r"[A-Za-z0-9_-]+", key):
        return key
    return json.dumps(key) if len(key) <= 60 else json.dumps(key[:57] + "...")


def join(path: str, key: str | int) -> str:
    """Extend a key path: ``join("a", "b") == "a.b"``, ``join("a", 0) == "a[0]"``."""
    if isinstance(key, int):
        return f"{path}[{key}]"
    return f"{path}.{quote(key)}" if path else quote(key)


def validate(doc: dict, schema: dict | Union, path: str = "") -> dict:
    """Check ``doc`` against ``schema`` and return a copy with defaults filled in.

    Raises
    ------
    SchemaError
        The first problem found, with its key path.
    """
    if isinstance(schema, Union):
        return _validate_union(doc, schema, path)
    unknown = [k for k in doc if k not in schema]
    if unknown:
        allowed = ", ".join(sorted(schema)) or "none"
        raise SchemaError(join(path, unknown[0]), f"unknown key (allowed here: {allowed})")
    out = {}
    for key, spec in schema.items():
        where = join(path, key)
        if key not in doc:
            if spec.required:
                raise SchemaError(where, f"missing required key ({spec.hint or _NAMES[spec.kind]})")
            if spec.default is not None:
                out[key] = validate_value(spec.default, spec, where)
            continue
        out[key] = validate_value(doc[key], spec, where)
    return out


def validate_value(value, spec: Field, where: str):
    """Type-check and check one value against its field."""
    if spec.kind == "density" and spec.count > 1 and isinstance(value, list):
        if len(value) != spec.count:
            raise SchemaError(where, f"must be one density or a list of {spec.count}")
        return [validate_value(x, Field("density"), join(where, i)) for i, x in enumerate(value)]
    if not _TYPES[spec.kind](value):
        raise SchemaError(
            where, f"must be {_NAMES[spec.kind]}, got {_toml_type(value)} {_show(value)}"
        )
    if spec.kind == "number" or (spec.kind == "density" and not isinstance(value, dict)):
        if not _finite(value):
            raise SchemaError(where, f"must be a finite number, got {_show(value)}")
        value = float(value)
    if spec.kind == "density" and not isinstance(value, dict) and nonnegative(value):
        raise SchemaError(where, f"density {nonnegative(value)}")
    if spec.kind == "density" and isinstance(value, dict):
        value = validate(value, DENSITY_TABLE, where)
        _check_along_u(value, where)
    if spec.kind == "table" and spec.table is not None:
        value = validate(value, spec.table, where)
    if spec.kind == "tables" and spec.table is not None:
        value = [validate(item, spec.table, join(where, i)) for i, item in enumerate(value)]
    if spec.check is not None:
        msg = spec.check(value)
        if msg:
            raise SchemaError(where, msg)
    return value


#: Deepest nesting of tables and arrays inside a typed table (profiles of profiles).
MAX_TABLE_NESTING = 16


def _depth(doc) -> int:
    """Nesting depth of tables and arrays in ``doc``, counted without recursion."""
    deepest, stack = 0, [(doc, 0)]
    while stack:
        node, level = stack.pop()
        if isinstance(node, dict | list):
            deepest = max(deepest, level + 1)
            if deepest > MAX_TABLE_NESTING:
                break
            stack.extend(
                (x, level + 1) for x in (node.values() if isinstance(node, dict) else node)
            )
    return deepest


def _validate_union(doc: dict, union: Union, path: str) -> dict:
    if _depth(doc) > MAX_TABLE_NESTING:
        raise SchemaError(path, f"nested more than {MAX_TABLE_NESTING} tables and arrays deep")
    kind = doc.get("type")
    variants = union.variants
    if kind is not None and not isinstance(kind, str):
        raise SchemaError(join(path, "type"), f"must be a string, got {_toml_type(kind)}")
    if kind is None:
        raise SchemaError(join(path, "type"), f"missing; one of {', '.join(variants)}")
    if kind not in variants:
        raise SchemaError(
            join(path, "type"), f"unknown type {kind!r}; one of {', '.join(variants)}"
        )
    return validate(doc, {"type": _TYPE} | variants[kind], path)


_TYPE = Field("str", doc="the type of the table, one of the registered names")


DENSITY_TABLE = {
    "along_u": Field(
        "list",
        required=True,
        check=numbers(min_length=1, each=nonnegative),
        hint="values >= 0 along u, linearly interpolated",
        doc="values >= 0 along u, linearly interpolated between their parameters",
    ),
    "u": Field(
        "list",
        check=numbers(min_length=1),
        doc="strictly increasing parameters of the values (default: evenly spaced over the "
        "curve's domain)",
    ),
}


def _check_along_u(value: dict, where: str) -> None:
    u = value.get("u")
    if u is None:
        return
    if len(u) != len(value["along_u"]):
        raise SchemaError(
            join(where, "u"), f"must have as many entries as along_u ({len(value['along_u'])})"
        )
    if any(b <= a for a, b in zip(u, u[1:], strict=False)):
        raise SchemaError(join(where, "u"), "must be strictly increasing")


#: Largest grids a scene may ask for (a larger one would exhaust memory, not be more exact).
MAX_GRID = (4001, 201)


# -- the scene document ---------------------------------------------------------------------
def _export_grid(x):
    if len(x) != 2 or not all(isinstance(a, int) and not isinstance(a, bool) for a in x):
        return f"must be two integers [nu, nv], got {x!r}"
    if min(x) < 3:
        return f"needs nu, nv >= 3, got {x!r}"
    if x[0] > MAX_GRID[0] or x[1] > MAX_GRID[1]:
        return f"at most {list(MAX_GRID)} nodes, got {x!r}"
    return None


def coordinate_letters(x) -> str | None:
    """Check a string of distinct coordinate letters ``x``, ``y``, ``r``."""
    return (
        None
        if x and set(x) <= set("xyr") and len(set(x)) == len(x)
        else (f"must be a non-empty combination of the letters x, y, r, got {x!r}")
    )


def disk_indices(x) -> str | None:
    """Check a non-empty list of integers (their range is checked against the curve)."""
    if not x or not all(isinstance(a, int) and not isinstance(a, bool) for a in x):
        return f"must be a non-empty list of disk indices, got {x!r}"
    return None


described(
    coordinate_letters, "letters of `x`, `y`, `r`, each once", pattern="^(?!.*(.).*\\1)[xyr]+$"
)
described(
    disk_indices, "disk indices (negative: from the end)", items={"type": "integer"}, minItems=1
)
_COUNTS = r"\s*[0-9]+\s*,\s*[0-9]+"
_GRID_PATTERN = rf"^\s*(gauss|aligned|(uniform\s*:)?{_COUNTS}|(gauss|aligned)\s*:{_COUNTS})\s*$"
described(
    grid_problem,
    "a grid spelling (see Grids)",
    oneOf=[
        {"type": "array", "items": {"type": "integer", "minimum": 3}, "minItems": 2, "maxItems": 2},
        {"type": "string", "pattern": _GRID_PATTERN},
    ],
)


#: The time profiles ``scale(t)`` of forces (``ddbsc.dynamics.forces`` registers them).
PROFILE = Union("profile")


#: The ``profile`` key of every force type.
PROFILE_FIELD = Field(
    "table",
    table=PROFILE,
    doc="time profile scale(t) multiplying the force (default: 1 at every time)",
)

#: The force types (``ddbsc.dynamics.forces`` registers them).
FORCE = Union("force")

#: The constraint types (``ddbsc.dynamics.constraints`` registers them).
CONSTRAINT = Union("constraint")

MATERIAL = {
    "mu": Field("density", doc="mass density (default 1)"),
    "gamma": Field("density", doc="damping density (default 0)"),
    "alpha": Field(
        "density",
        count=2,
        doc="tension density, or [alpha11, alpha22] along u and across v (default 0)",
    ),
    "beta": Field(
        "density",
        count=3,
        doc="rigidity density, or [beta11, beta12, beta22] (default 0)",
    ),
}


def _color(value: str) -> str | None:
    if re.fullmatch(r"#(?:[0-9a-fA-F]{3}){1,2}", value):
        return None
    return f"must be a colour #rrggbb (or #rgb), got {json.dumps(value)}"


CURVE = {
    "name": Field("str", doc="name of the curve in the output (default: its key path)"),
    "color": Field(
        "str",
        check=_color,
        doc="fill colour of the curve in `ddbsc render`'s pictures, videos and SVGs, #rrggbb",
    ),
    "disks": Field(
        "list",
        required=True,
        check=matrix(3),
        hint="rows [x, y, r]",
        doc="control disks, rows [x, y, r] (centre and radius)",
    ),
    "degree": Field("int", default=3, doc="degree of the B-spline basis"),
    "knots": Field(
        "list",
        check=numbers(min_length=2),
        doc="knot vector, len(disks) + degree + 1 values (default: clamped uniform on [0, 1])",
    ),
    "material": Field("table", table=MATERIAL, doc="overrides of the scene material"),
    "constraints": Field(
        "tables", table=CONSTRAINT, doc="constraints of this curve, after the scene's"
    ),
    "forces": Field("tables", table=FORCE, doc="forces on this curve, after the scene's"),
}


def _direction(x) -> str | None:
    if x == "normal" or (_is_number(x) and _finite(x)):
        return None
    return f'must be an angle in degrees or "normal", got {_show(x)}'


def _spread(x) -> str | None:
    return None if _finite(x) and 0 <= x < 1 else f"must lie in [0, 1), got {_show(x)}"


def _whole(minimum: int) -> Check:
    return described(
        lambda x: None if x >= minimum else f"must be >= {minimum}, got {x}",
        f">= {minimum}",
        minimum=minimum,
    )


described(_direction, 'degrees, or `"normal"`', oneOf=[{"type": "number"}, {"enum": ["normal"]}])
described(_spread, "in [0, 1)", minimum=0, exclusiveMaximum=1)

#: Where the roots of a ``[[strands]]`` table are (one of line, arc, box).
ROOTS = {
    "line": Field(
        "list",
        check=matrix(2),
        doc="a polyline [[x, y], ...] of two points or more: roots evenly spaced along it by arc "
        "length",
    ),
    "arc": Field(
        "list",
        check=numbers(5),
        doc="[cx, cy, radius, from, to]: roots evenly spaced on the arc (angles in degrees)",
    ),
    "box": Field(
        "list",
        check=matrix(2),
        doc="[[x0, y0], [x1, y1]]: roots uniformly at random in the rectangle, in order of x",
    ),
    "jitter": Field(
        "number",
        default=0.0,
        check=nonnegative,
        doc="random move of each root along a line or an arc, in +-jitter of the spacing",
    ),
}

#: A ``[[strands]]`` table: strands grown procedurally (:func:`~ddbsc.scenes.hair.grow_strands`).
STRANDS = {
    "name": Field("str", doc="names of the strands: NAME-0, NAME-1, ... (default strands[k])"),
    "count": Field("int", required=True, check=_whole(1), doc="number of strands"),
    "disks": Field("int", default=8, check=_whole(2), doc="control disks per strand"),
    "degree": Field("int", default=3, doc="degree of the B-spline basis"),
    "roots": Field(
        "table",
        required=True,
        table=ROOTS,
        hint="a table with one of line, arc, box",
        doc="where the strands grow from: one of line, arc, box",
    ),
    "length": Field("number", required=True, check=positive, doc="mean length of a strand"),
    "radius": Field("number", required=True, check=positive, doc="radius at the root"),
    "taper": Field(
        "number",
        default=1.0,
        check=described(
            lambda x: None if 0 < x <= 1 else f"must lie in (0, 1], got {_show(x)}",
            "in (0, 1]",
            exclusiveMinimum=0,
            maximum=1,
        ),
        doc="tip radius over root radius",
    ),
    "direction": Field(
        "any",
        default=90.0,
        check=_direction,
        doc='growth direction at the root in degrees (90: up), or "normal" to the root line',
        unit="deg",
    ),
    "fan": Field("number", default=0.0, doc="directions spread over the strands", unit="deg"),
    "direction_spread": Field(
        "number",
        default=0.0,
        check=nonnegative,
        doc="random +- change of the direction",
        unit="deg",
    ),
    "length_spread": Field(
        "number", default=0.0, check=_spread, doc="random relative +- change of the length"
    ),
    "radius_spread": Field(
        "number", default=0.0, check=_spread, doc="random relative +- change of the radius"
    ),
    "bend": Field(
        "number", default=0.0, doc="turn of the tangent from root to tip (+: left)", unit="deg"
    ),
    "bend_spread": Field(
        "number", default=0.0, check=nonnegative, doc="random +- change of the bend", unit="deg"
    ),
    "curl": Field(
        "number",
        default=0.0,
        check=nonnegative,
        doc="amplitude of a sideways wave growing from the root, relative to the length",
    ),
    "curl_spread": Field(
        "number", default=0.0, check=_spread, doc="random relative +- change of the curl"
    ),
    "waves": Field("number", default=1.0, check=positive, doc="wave periods along a strand"),
    "seed": Field(
        "int", default=0, doc="seed of the random spreads: the same seed, the same strands"
    ),
    "material": Field("table", table=MATERIAL, doc="overrides of the scene material"),
    "constraints": Field(
        "tables", table=CONSTRAINT, doc="constraints of every strand, after the scene's"
    ),
    "forces": Field("tables", table=FORCE, doc="forces on every strand, after the scene's"),
}

SCENE = {
    "scene": Field(
        "table",
        table={
            "name": Field("str", doc="name of the scene (default: the file name)"),
            "description": Field("str", default="", doc="one line for `ddbsc scenes`"),
        },
        doc="name and description",
    ),
    "material": Field("table", table=MATERIAL, doc="densities of every curve"),
    "simulation": Field(
        "table",
        default={},
        table={
            "scheme": Field(
                "str",
                default="implicit",
                check=one_of("implicit", "explicit", "alpha"),
                doc="time integration: implicit (eqs. 22/23, first order), explicit (eqs. "
                "24/25) or alpha (generalized-alpha: second order, implicit, Newton on the "
                "exact tangent)",
            ),
            "rho_inf": Field(
                "number",
                default=0.8,
                check=lambda x: (
                    None if _finite(x) and 0 <= x <= 1 else f"must lie in [0, 1], got {_show(x)}"
                ),
                doc="scheme alpha: spectral radius at infinite step size (1: no numerical "
                "dissipation; smaller: the unresolved high frequencies are damped)",
            ),
            "inertia": Field(
                "str",
                default="consistent",
                check=one_of("consistent", "paper"),
                doc="inertia term: I p' in full, or the paper's literal int mu J^T s(t - dt)",
            ),
            "mass": Field(
                "str",
                default="current",
                check=one_of("current", "extrapolate"),
                doc="implicit scheme: matrices at t + dt taken as M(t), or 2 M(t) - M(t - dt)",
            ),
            "rest": Field(
                "str",
                check=one_of("initial"),
                doc="measure the elastic energy from the curves as drawn (a rest shape: "
                "strokes, tails and leaves keep their form) instead of from zero (the paper)",
            ),
            "dt": Field("number", default=0.008, check=positive, doc="time step", unit="s"),
            "tolerance": Field(
                "number",
                check=positive,
                doc="schemes implicit and alpha: adaptive substeps keeping each substep's "
                "local error estimate below this fraction of the curves' extent (dt stays "
                "the step of the frames)",
            ),
            "monitor": Field(
                "bool",
                default=True,
                doc="check every step's energy balance and growth; a step that creates "
                "energy stops the run with a message naming the step and a smaller dt",
            ),
            "duration": Field(
                "number", check=positive, doc="simulated time (default: 100 steps)", unit="s"
            ),
            "steps": Field(
                "int",
                check=described(
                    lambda x: None if x >= 1 else f"must be >= 1, got {x}", ">= 1", minimum=1
                ),
                doc="number of steps, instead of duration",
            ),
            "grid": Field(
                "grid",
                default="gauss",
                check=grid_problem,
                doc="assembly grid: Gauss points (default) or the paper's finite differences, "
                "on its uniform grid or knot-aligned (see Grids)",
            ),
            "grid_tolerance": Field(
                "number",
                default=1e-6,
                check=positive,
                doc='default grid "gauss": the relative error of K its rule must reach on '
                "the initial curves (a warning when 32 points per span and across v do not "
                "reach it); the error reached is in summary.json",
            ),
        },
        doc="time stepping and assembly",
    ),
    "output": Field(
        "table",
        default={},
        table={
            "every": Field(
                "int",
                default=1,
                check=described(lambda x: None if x >= 1 else "must be >= 1", ">= 1", minimum=1),
                doc="save every k-th step (and the last)",
            ),
            "grid": Field(
                "list",
                check=described(
                    _export_grid,
                    "2 integers >= 3",
                    items={"type": "integer", "minimum": 3},
                    minItems=2,
                    maxItems=2,
                ),
                doc="nodes [nu, nv] of the exported region mesh (default [81, 21]); the "
                "outline and skeleton are sampled in proportion (200 points a side at 81)",
            ),
        },
        doc="what is written",
    ),
    "curves": Field(
        "tables",
        table=CURVE,
        check=described(lambda x: None if x else "empty", "at least one", minItems=1),
        doc="the curves, each simulated on its own (a scene has curves, strands or both)",
    ),
    "strands": Field(
        "tables",
        table=STRANDS,
        check=described(lambda x: None if x else "empty", "at least one", minItems=1),
        doc="strands grown procedurally, many from a few lines (hair, fur, grass)",
    ),
    "constraints": Field("tables", table=CONSTRAINT, doc="applied to every curve"),
    "forces": Field("tables", table=FORCE, doc="applied to every curve"),
    "sweep": Field("table", doc='key path -> list of values, e.g. "material.alpha" = [40, 80]'),
}
