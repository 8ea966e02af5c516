"""Material densities: mass, damping, tension and rigidity over the parameter domain."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .errors import MaterialError

#: Names of the seven scalar densities of the energy functional, in a fixed order.
DENSITIES = ("mu", "gamma", "alpha11", "alpha22", "beta11", "beta12", "beta22")


def _split(value, names: tuple[str, ...], what: str) -> dict:
    if isinstance(value, tuple | list) and not isinstance(value, np.ndarray):
        if len(value) != len(names):
            raise MaterialError(f"{what} must be a scalar or a {len(names)}-tuple {names}")
        return dict(zip(names, value, strict=True))
    return dict.fromkeys(names, value)


@dataclass(frozen=True, init=False)
class Material:
    """Densities of the D-DBSC energy functional.

    Each density is a scalar, a callable ``f(u, v)`` (vectorised over arrays), or an array
    of values on the assembly grid, shape ``(nu, nv)``.

    Parameters
    ----------
    mu : density
        Mass density.
    gamma : density
        Damping density.
    alpha : density or (alpha11, alpha22)
        Tension; a single value sets both.
    beta : density or (beta11, beta12, beta22)
        Rigidity; a single value sets all three.

    Examples
    --------
    >>> m = Material(mu=30, gamma=10, alpha=40, beta=10)   # Table 1 of the paper
    >>> m.alpha11, m.beta12
    (40.0, 10.0)
    """

    mu: float | Callable | np.ndarray
    gamma: float | Callable | np.ndarray
    alpha11: float | Callable | np.ndarray
    alpha22: float | Callable | np.ndarray
    beta11: float | Callable | np.ndarray
    beta12: float | Callable | np.ndarray
    beta22: float | Callable | np.ndarray

    def __init__(self, mu=1.0, gamma=0.0, alpha=0.0, beta=0.0):
        values = {"mu": mu, "gamma": gamma}
        values |= _split(alpha, ("alpha11", "alpha22"), "alpha")
        values |= _split(beta, ("beta11", "beta12", "beta22"), "beta")
        for name, value in values.items():
            object.__setattr__(self, name, _check_density(name, value))

    def density(self, name: str, u: np.ndarray, v: np.ndarray) -> np.ndarray | float:
        """Values of density ``name`` at parameters ``u, v``.

        Parameters
        ----------
        name : str
            One of :data:`DENSITIES`.
        u, v : ndarray, shape (nu, nv)
            Parameters; for a density given as grid values they must be the grid's nodes.

        Returns
        -------
        float or ndarray, shape (nu, nv)

        Raises
        ------
        MaterialError
            For an unknown ``name``, or a density function whose values are not numbers of
            the shape of ``u`` (or one that broadcasts to it), finite and >= 0.
        """
        if name not in DENSITIES:
            raise MaterialError(f"no density {name!r}; the densities are {', '.join(DENSITIES)}")
        value = getattr(self, name)
        if callable(value):
            try:
                out = np.broadcast_to(np.asarray(value(u, v), dtype=float), np.shape(u))
            except (TypeError, ValueError) as err:
                raise MaterialError(
                    f"density {name}(u, v) must return numbers of the shape of u, "
                    f"{np.shape(u)} ({type(err).__name__}: {' '.join(str(err).split())[:80]})"
                ) from None
            if not np.all(np.isfinite(out)):
                raise MaterialError(f"density {name}(u, v) returned non-finite values")
            if np.any(out < 0):
                raise MaterialError(f"density {name}(u, v) returned negative values")
            return out
        if isinstance(value, np.ndarray):
            if value.shape != np.shape(u):
                raise MaterialError(
                    f"density {name} was given on a {value.shape} grid, but the assembly grid "
                    f"is {np.shape(u)}"
                )
            return value
        return value

    def is_zero(self, name: str) -> bool:
        """True if density ``name`` is the scalar zero (its term can be skipped)."""
        value = getattr(self, name)
        return not callable(value) and not isinstance(value, np.ndarray) and value == 0.0


def _check_density(name: str, value):
    if callable(value):
        return value
    try:
        scalar = np.ndim(value) == 0
    except (TypeError, ValueError):
        raise MaterialError(
            f"density {name} must be a number, a callable f(u, v) or a (nu, nv) array"
        ) from None
    if scalar:
        if isinstance(value, str | bytes | bool | np.bool_):
            raise MaterialError(f"density {name} must be a number, got {value!r}")
        try:
            value = float(value)
        except (TypeError, ValueError, OverflowError):
            raise MaterialError(
                f"density {name} must be a number, a callable f(u, v) or a grid array, "
                f"got {value!r}"
            ) from None
        if not np.isfinite(value) or value < 0:
            raise MaterialError(f"density {name} must be finite and >= 0, got {value}")
        return value
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError, OverflowError) as exc:
        raise MaterialError(
            f"density {name} on the grid must be a (nu, nv) array of numbers: {exc}"
        ) from None
    if arr.ndim != 2:
        raise MaterialError(f"density {name} on the grid must be a (nu, nv) array, got {arr.shape}")
    if not np.all(np.isfinite(arr)) or np.any(arr < 0):
        raise MaterialError(f"density {name} on the grid must be finite and >= 0")
    arr.setflags(write=False)
    return arr
