"""Time-stepping schemes: one module each, behind the :class:`~.base.Scheme` protocol.

A new scheme is a module here with a class that has ``name`` and ``step(sim)``, and one line
in :data:`REGISTRY` (its name also in :data:`ddbsc.dynamics.integrators.SCHEMES`, which the
arguments are checked against).
"""

from __future__ import annotations

from .alpha import GeneralizedAlpha
from .base import Scheme
from .explicit import Explicit
from .implicit import Implicit
from .implicit_rest import ImplicitRest

#: ``scheme=`` -> (its class, its class with a rest shape).
REGISTRY = {
    "implicit": (Implicit, ImplicitRest),
    "explicit": (Explicit, Explicit),
    "alpha": (GeneralizedAlpha, GeneralizedAlpha),
}


def scheme_for(name: str, rest: bool) -> Scheme:
    """The scheme ``name`` (with a rest shape if ``rest``)."""
    return REGISTRY[name][1 if rest else 0]()


__all__ = [
    "REGISTRY",
    "Explicit",
    "GeneralizedAlpha",
    "Implicit",
    "ImplicitRest",
    "Scheme",
    "scheme_for",
]
