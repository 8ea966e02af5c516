"""The types of a scene file's typed tables, once the engine has declared them.

The declarations (:class:`~ddbsc.declarations.SceneType`, :func:`~ddbsc.declarations.scene_type`,
:class:`~ddbsc.declarations.Field`) live in :mod:`ddbsc.declarations`, below the engine; the
engine modules declare their types there. This module imports those modules, so that the
built-in types are registered wherever the scenes read the registry.
"""

from __future__ import annotations

from ..declarations import KINDS, SceneType, lookup, register, scene_type, types, unregister
from ..dynamics import constraints as _constraints  # noqa: F401 - registers its types
from ..dynamics import forces as _forces  # noqa: F401 - registers its types

__all__ = ["KINDS", "SceneType", "lookup", "register", "scene_type", "types", "unregister"]
