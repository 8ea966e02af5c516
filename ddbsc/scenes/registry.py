"""The types of a scene file's typed tables, each declared once, next to its engine class.

A force, a constraint or a time profile in a scene file is a table told apart by its
``type`` key (``{type = "gravity", g = [0, -9.81]}``). Each type is a :class:`SceneType`: its
name, the schema of its other keys (:class:`~ddbsc.scenes.schema.Field` objects with their
docs, defaults and checks), the builder of its engine object and an example table. The
engine modules declare theirs with :func:`scene_type` on the class (or profile function)::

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

The schema (:data:`ddbsc.scenes.schema.FORCE`, ``CONSTRAINT``, ``PROFILE``), the builders of
:mod:`ddbsc.scenes.build` and the scene reference read them from here, in the order they were
registered (the order of error messages such as ``unknown type 'x'; one of ...``). The
built-in types are registered when :mod:`ddbsc.dynamics.forces` and
:mod:`ddbsc.dynamics.constraints` are imported, which importing ``ddbsc`` (or the scene
loader) does.

This module and :mod:`ddbsc.scenes.schema` import nothing but the standard library, so that
the engine modules can declare their types without importing the scene loader.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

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
    fields: Mapping[str, Any]  # of schema.Field: the schema imports this module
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


def _builtin() -> None:
    """Register the built-in types (declared in the engine modules) if not yet imported."""
    import importlib

    for module in ("ddbsc.dynamics.forces", "ddbsc.dynamics.constraints"):
        importlib.import_module(module)


def types(kind: str) -> Mapping[str, SceneType]:
    """The registered types of ``kind`` by name, in registration order (a read-only view).

    The built-in types are registered on first use (importing the engine modules that
    declare them), so that the schema is complete however ``ddbsc`` was imported.

    Raises
    ------
    KeyError
        For an unknown kind.
    """
    _builtin()
    return MappingProxyType(_TYPES[kind])


def lookup(kind: str, name: str) -> SceneType:
    """The registered type ``name`` of ``kind``.

    Raises
    ------
    KeyError
        If it is not registered (a table that passed the schema always is).
    """
    _builtin()
    try:
        return _TYPES[kind][name]
    except KeyError:
        known = ", ".join(_TYPES.get(kind, {})) or "none"
        raise KeyError(f"no {kind} type {name!r} is registered (registered: {known})") from None


__all__ = ["KINDS", "SceneType", "lookup", "register", "scene_type", "types", "unregister"]
