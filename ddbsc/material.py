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

    @classmethod
    def rod(
        cls,
        rest,
        *,
        mass,
        stretching,
        bending,
        damping=0.0,
        radius=None,
    ) -> Material:
        """Densities that make a curve with ``rest=rest`` the rod with these properties.

        All properties are per unit length of the rest curve (numbers, or callables of u):
        ``mass`` (rho A), ``stretching`` (EA), ``bending`` (EI), ``damping`` (viscous, per
        unit length and velocity), and ``radius``, the stiffness of the radius against its
        rest value (an axial-like stiffness of the radial strain ``(r - r0)/r0``; default
        ``stretching``; 0 leaves the radii free, fix them with ``ConstantRadii``).

        The paper's densities are per unit parameter area: with ``a0(u) = |c0'(u)|`` the
        rest curve's parameter speed (``ds = a0 du``) and ``int dv = 2``,

        ``mu = rho A a0 / 2``, ``gamma = damping a0 / 2``, ``alpha11 = EA / (2 a0)``,
        ``beta11 = EI / (2 a0^3)``, ``alpha22 = radius a0 / (2 r0^2)``, ``beta12 = 0``,

        so that a thin strand's kinetic energy is ``rho A/2 |c'|^2`` per length, its
        stretch energy ``EA/2 ((a - a0)/a0)^2`` and its bending energy
        ``EI/2 (kappa - kappa0)^2`` (``docs/rest-shapes.md``). Stretch is measured on the
        skeleton, so EA and EI are what is given at any width.

        Parameters
        ----------
        rest : DiskBSpline
            The rest curve (the same as the simulation's ``rest``).

        Examples
        --------
        >>> from ddbsc import DiskBSpline, Material
        >>> strand = DiskBSpline([[0, 0, 0.01], [1/3, 0, 0.01], [2/3, 0, 0.01], [1, 0, 0.01]])
        >>> m = Material.rod(strand, mass=0.1, stretching=1e4, bending=1e-2)
        >>> round(float(m.density("beta11", 0.5, 0.0)), 6)  # EI / (2 a0^3), a0 = 1
        0.005
        """

        def per_length(value, name):
            if callable(value):
                return value
            value = _check_density(name, value)
            return lambda u: value

        props = {
            "mass": per_length(mass, "mass"),
            "stretching": per_length(stretching, "stretching"),
            "bending": per_length(bending, "bending"),
            "damping": per_length(damping, "damping"),
            "radius": per_length(stretching if radius is None else radius, "radius"),
        }

        def speed(u):
            dc = rest.skeleton(u, 1)
            return np.hypot(dc[..., 0], dc[..., 1])

        def density(formula):
            def f(u, v):
                u = np.asarray(u, dtype=float)
                return formula(u, speed(u)) + 0.0 * np.asarray(v)

            return f

        no_damping = not callable(damping) and float(damping) == 0.0
        return cls(
            mu=density(lambda u, a: props["mass"](u) * a / 2),
            gamma=0.0 if no_damping else density(lambda u, a: props["damping"](u) * a / 2),
            alpha=(
                density(lambda u, a: props["stretching"](u) / (2 * a)),
                density(lambda u, a: props["radius"](u) * a / (2 * rest.radius(u) ** 2)),
            ),
            beta=(density(lambda u, a: props["bending"](u) / (2 * a**3)), 0.0, 0.0),
        )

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
