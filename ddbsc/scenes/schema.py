"""The scene file schema, declared as data, and the one function that checks a document.

A table is a dict ``key -> Field``. A field says which TOML types it accepts, whether it is
required, its default, and an optional ``check`` returning an error text (or ``None``). Arrays
of tables whose entries have a ``type`` key are :class:`Union` s: one table per type. Every
error names the key path, e.g. ``curves[1].forces[0].profile.frequency``.
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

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
        (array of tables), ``"density"`` (number or ``{along_u, u}`` table) or ``"any"``.
    required : bool
    default : object
    check : callable, optional
        ``check(value) -> message or None`` after the type check.
    table : dict or Union, optional
        Schema of a ``"table"`` value or of each entry of ``"tables"``.
    doc : str
    count : int
        For ``"density"``: also accept a list of ``count`` densities (``alpha``, ``beta``).
    """

    kind: str
    required: bool = False
    default: Any = None
    check: Check | None = None
    table: dict | Union | None = None
    doc: str = ""
    count: int = 1


@dataclass(frozen=True)
class Union:
    """Tables told apart by their ``type`` key: ``variants[type]`` is each one's schema."""

    variants: dict[str, dict] = field(default_factory=dict)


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


def positive(x) -> str | None:
    return None if _finite(x) and x > 0 else f"must be > 0, got {_show(x)}"


def nonnegative(x) -> str | None:
    return None if _finite(x) and x >= 0 else f"must be >= 0, got {_show(x)}"


def finite(x) -> str | None:
    return None if _finite(x) else f"must be finite, got {_show(x)}"


def one_of(*choices: str) -> Check:
    def check(x):
        return (
            None if x in choices else f"must be one of {', '.join(map(repr, choices))}, got {x!r}"
        )

    return check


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

    return check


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

    return check


def all_checks(*checks: Check) -> Check:
    def check(x):
        for c in checks:
            msg = c(x)
            if msg:
                return msg
        return None

    return check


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
                raise SchemaError(where, f"missing required key ({spec.doc or _NAMES[spec.kind]})")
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


def _validate_union(doc: dict, union: Union, path: str) -> dict:
    kind = doc.get("type")
    if kind is not None and not isinstance(kind, str):
        raise SchemaError(join(path, "type"), f"must be a string, got {_toml_type(kind)}")
    if kind is None:
        raise SchemaError(join(path, "type"), f"missing; one of {', '.join(union.variants)}")
    if kind not in union.variants:
        raise SchemaError(
            join(path, "type"), f"unknown type {kind!r}; one of {', '.join(union.variants)}"
        )
    return validate(doc, {"type": Field("str")} | union.variants[kind], path)


DENSITY_TABLE = {
    "along_u": Field(
        "list",
        required=True,
        check=numbers(min_length=1, each=nonnegative),
        doc="values >= 0 along u, linearly interpolated",
    ),
    "u": Field("list", check=numbers(min_length=1), doc="parameters of the values (default even)"),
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
def _grid(x):
    if len(x) != 2 or not all(isinstance(a, int) and not isinstance(a, bool) for a in x):
        return f"must be two integers [nu, nv], got {x!r}"
    if min(x) < 3:
        return f"needs nu, nv >= 3, got {x!r}"
    if x[0] > MAX_GRID[0] or x[1] > MAX_GRID[1]:
        return f"at most {list(MAX_GRID)} nodes, got {x!r}"
    return None


def _coords(x):
    return (
        None
        if x and set(x) <= set("xyr") and len(set(x)) == len(x)
        else (f"must be a non-empty combination of the letters x, y, r, got {x!r}")
    )


def _disk_indices(x):
    if not x or not all(isinstance(a, int) and not isinstance(a, bool) for a in x):
        return f"must be a non-empty list of disk indices, got {x!r}"
    return None


def _position(x):
    return numbers(2)(x)


def _vector2(x):
    return numbers(2)(x)


def _vector3(x):
    return numbers(3)(x)


PROFILE = Union(
    {
        "constant": {"value": Field("number", default=1.0, check=finite)},
        "ramp": {"duration": Field("number", required=True, check=positive)},
        "sinusoid": {
            "frequency": Field("number", required=True, check=positive, doc="Hz"),
            "amplitude": Field("number", default=1.0, check=finite),
            "offset": Field("number", default=0.0, check=finite),
            "phase": Field("number", default=0.0, check=finite, doc="radians"),
        },
    }
)

_PROFILE = Field("table", table=PROFILE, doc="time profile scale(t)")

FORCE = Union(
    {
        "distributed": {
            "value": Field("list", required=True, check=_vector2, doc="[fx, fy] per unit area"),
            "profile": _PROFILE,
        },
        "gravity": {
            "g": Field("list", required=True, check=_vector2, doc="[gx, gy]; force = mu g"),
            "profile": _PROFILE,
        },
        "normal": {
            "along_u": Field(
                "list", required=True, check=numbers(), doc="magnitudes along u (interpolated)"
            ),
            "profile": _PROFILE,
        },
        "point": {
            "u": Field("number", required=True, check=finite),
            "v": Field("number", default=0.0, check=finite),
            "force": Field("list", required=True, check=_vector2),
            "profile": _PROFILE,
        },
        "disk": {
            "disk": Field("int", required=True),
            "force": Field("list", required=True, check=_vector3, doc="[fx, fy, fr]"),
            "profile": _PROFILE,
        },
    }
)

CONSTRAINT = Union(
    {
        "fix_ends": {"coords": Field("str", default="xy", check=_coords)},
        "fix_middle": {"coords": Field("str", default="xy", check=_coords)},
        "fix_disks": {
            "disks": Field("list", required=True, check=_disk_indices),
            "coords": Field("str", default="xyr", check=_coords),
        },
        "constant_radii": {},
        "pin_point": {
            "u": Field("number", required=True, check=finite),
            "position": Field("list", check=_position),
        },
        "linear": {
            "A": Field("list", required=True, check=matrix(), doc="rows of A in A p + b = 0"),
            "b": Field("list", required=True, check=numbers()),
        },
    }
)

MATERIAL = {
    "mu": Field("density", doc="mass density"),
    "gamma": Field("density", doc="damping density"),
    "alpha": Field("density", count=2, doc="tension, or [alpha11, alpha22]"),
    "beta": Field("density", count=3, doc="rigidity, or [beta11, beta12, beta22]"),
}

CURVE = {
    "name": Field("str"),
    "disks": Field("list", required=True, check=matrix(3), doc="rows [x, y, r]"),
    "degree": Field("int", default=3),
    "knots": Field("list", check=numbers(min_length=2)),
    "material": Field("table", table=MATERIAL, doc="overrides of the scene material"),
    "constraints": Field("tables", table=CONSTRAINT),
    "forces": Field("tables", table=FORCE),
}

SCENE = {
    "scene": Field(
        "table",
        table={"name": Field("str"), "description": Field("str", default="")},
    ),
    "material": Field("table", table=MATERIAL),
    "simulation": Field(
        "table",
        default={},
        table={
            "scheme": Field("str", default="implicit", check=one_of("implicit", "explicit")),
            "inertia": Field("str", default="consistent", check=one_of("consistent", "paper")),
            "mass": Field("str", default="current", check=one_of("current", "extrapolate")),
            "dt": Field("number", default=0.008, check=positive),
            "duration": Field("number", check=positive, doc="simulated seconds"),
            "steps": Field("int", check=lambda x: None if x >= 1 else f"must be >= 1, got {x}"),
            "grid": Field(
                "list",
                check=_grid,
                doc="the paper's finite-difference assembly grid [nu, nv] (default: Gauss points)",
            ),
        },
    ),
    "output": Field(
        "table",
        default={},
        table={
            "every": Field("int", default=1, check=lambda x: None if x >= 1 else "must be >= 1"),
            "grid": Field("list", check=_grid, doc="exported region grid [nu, nv]"),
        },
    ),
    "curves": Field("tables", required=True, table=CURVE, check=lambda x: None if x else "empty"),
    "constraints": Field("tables", table=CONSTRAINT, doc="applied to every curve"),
    "forces": Field("tables", table=FORCE, doc="applied to every curve"),
    "sweep": Field("table", doc='key path -> list of values, e.g. "material.alpha" = [40, 80]'),
}
