"""Declarations of the typed tables of a scene file: fields, checks and the type registry.

A force, a constraint or a time profile in a scene file is a table told apart by its
``type`` key (``{type = "gravity", g = [0, -9.81]}``). Each type is a :class:`SceneType`: its
name, the schema of its other keys (:class:`Field` objects with their docs, defaults and
checks), the builder of its engine object and an example table. The engine modules declare
theirs with :func:`scene_type` on the class (or profile function)::

    @scene_type(
        "force",
        "gravity",
        fields={"g": Field("list", required=True, check=numbers(2), doc="..."),
                "profile": PROFILE_FIELD},
        build=lambda spec, body, scale: Gravity(np.array(spec["g"], dtype=float), scale),
        example={"g": [0.0, -9.81]},
    )
    @dataclass(frozen=True)
    class Gravity: ...

The scene schema (:mod:`ddbsc.scenes.schema`: :data:`FORCE`, :data:`CONSTRAINT`,
:data:`PROFILE` are its unions), the builders of :mod:`ddbsc.scenes.build` and the scene
reference read the registry in the order the types were registered (the order of error
messages such as ``unknown type 'x'; one of ...``). The built-in types are registered when
:mod:`ddbsc.dynamics.forces` and :mod:`ddbsc.dynamics.constraints` are imported;
:mod:`ddbsc.scenes.registry` imports them.

This module sits below every folder and imports nothing but the standard library: it knows
nothing of scene files, so that the engine declares its types without importing the scenes.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

Check = Callable[[Any], str | None]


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
        return {name: dict(entry.fields) for name, entry in types(self.kind).items()}


# -- checks -------------------------------------------------------------------------------
def is_number(x) -> bool:
    return isinstance(x, int | float) and not isinstance(x, bool)


def is_finite(x) -> bool:
    try:
        return math.isfinite(float(x))
    except OverflowError:  # a TOML integer beyond the float range
        return False


def show(x) -> str:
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
    return None if is_finite(x) and x > 0 else f"must be > 0, got {show(x)}"


def nonnegative(x) -> str | None:
    return None if is_finite(x) and x >= 0 else f"must be >= 0, got {show(x)}"


def finite(x) -> str | None:
    return None if is_finite(x) else f"must be finite, got {show(x)}"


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
        if not all(is_number(a) for a in x):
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


# -- the registry ---------------------------------------------------------------------------
#: The kinds of typed tables and where they appear in a scene file.
KINDS = {
    "constraint": "entries of [[constraints]] and of a curve's constraints",
    "force": "entries of [[forces]] and of a curve's forces",
    "profile": "the profile table of a force (its time profile scale(t))",
}

_TYPES: dict[str, dict[str, SceneType]] = {kind: {} for kind in KINDS}


@dataclass(frozen=True)
class SceneType:
    """One type of a scene table: name, schema, builder and example.

    Parameters
    ----------
    kind : str
        One of :data:`KINDS`.
    name : str
        The value of the table's ``type`` key.
    fields : mapping of str to Field
        The table's other keys.
    build : callable
        The engine object of a validated table (defaults filled in): ``build(spec, body)``
        for a constraint, ``build(spec, body, scale)`` for a force (``scale`` is its time
        profile, :func:`ddbsc.dynamics.forces.constant` when the table has none), ``build(spec)``
        for a profile (returns ``scale(t)``). ``body`` is the
        :class:`~ddbsc.scenes.loader.Body` the object is for.
    example : dict
        A valid table of this type without its ``type`` key, for a curve of 5 disks on
        the domain [0, 1] (the reference shows it; the tests build it).
    check : callable, optional
        ``check(spec, body) -> (key, message) or None``: what the schema cannot see, checked
        against the body's curve when the scene is loaded (after the generic checks of disk
        indices and parameters, :func:`ddbsc.scenes.build.check_references`).
    doc : str
        One line for the scene reference.
    target : object
        What the declaration is attached to (the engine class or profile function).
    """

    kind: str
    name: str
    fields: Mapping[str, Field]
    build: Callable[..., Any]
    example: dict
    check: Callable[[dict, Any], tuple[str, str] | None] | None = None
    doc: str = ""
    target: Any = field(default=None, compare=False)


def register(entry: SceneType) -> SceneType:
    """Add a scene type; it is then valid in scene files and built by the loader.

    Raises
    ------
    ValueError
        For an unknown kind, a name already registered for the kind, or a ``type`` field.
    """
    if entry.kind not in _TYPES:
        raise ValueError(f"unknown kind {entry.kind!r} of scene type; one of {', '.join(KINDS)}")
    if not isinstance(entry.name, str) or not entry.name:
        raise ValueError(f"a scene type needs a name, got {entry.name!r}")
    if entry.name in _TYPES[entry.kind]:
        raise ValueError(f"{entry.kind} type {entry.name!r} is already registered")
    if "type" in entry.fields:
        raise ValueError(f"{entry.kind} type {entry.name!r}: 'type' is not a field of its own")
    _TYPES[entry.kind][entry.name] = entry
    return entry


def unregister(kind: str, name: str) -> SceneType:
    """Remove a registered scene type and return it (for tests and plugins).

    Raises
    ------
    KeyError
        If no such type is registered.
    """
    lookup(kind, name)
    return _TYPES[kind].pop(name)


def scene_type(
    kind: str,
    name: str,
    *,
    fields: Mapping[str, Any],
    build: Callable[..., Any],
    example: dict,
    check: Callable[[dict, Any], tuple[str, str] | None] | None = None,
    doc: str | None = None,
) -> Callable[[Any], Any]:
    """Decorator: register the decorated class or function as the scene type ``name``.

    The decorated object is returned unchanged and recorded as the type's ``target``;
    ``doc`` defaults to the first line of its docstring. See :class:`SceneType` for the
    parameters.
    """

    def declare(target):
        text = doc if doc is not None else (target.__doc__ or "").strip().split("\n")[0]
        register(SceneType(kind, name, dict(fields), build, example, check, text, target))
        return target

    return declare


def types(kind: str) -> Mapping[str, SceneType]:
    """The registered types of ``kind`` by name, in registration order (a read-only view).

    The built-in types are those of the modules imported so far (``ddbsc.dynamics``
    declares them; :mod:`ddbsc.scenes.registry` imports it).

    Raises
    ------
    KeyError
        For an unknown kind.
    """
    return MappingProxyType(_TYPES[kind])


def lookup(kind: str, name: str) -> SceneType:
    """The registered type ``name`` of ``kind``.

    Raises
    ------
    KeyError
        If it is not registered (a table that passed the schema always is).
    """
    try:
        return _TYPES[kind][name]
    except KeyError:
        known = ", ".join(_TYPES.get(kind, {})) or "none"
        raise KeyError(f"no {kind} type {name!r} is registered (registered: {known})") from None


__all__ = [
    "CONSTRAINT",
    "FORCE",
    "KINDS",
    "PROFILE",
    "PROFILE_FIELD",
    "Check",
    "Field",
    "SceneType",
    "Union",
    "coordinate_letters",
    "described",
    "disk_indices",
    "finite",
    "is_finite",
    "is_number",
    "lookup",
    "matrix",
    "nonnegative",
    "numbers",
    "one_of",
    "positive",
    "register",
    "scene_type",
    "show",
    "types",
    "unregister",
]
