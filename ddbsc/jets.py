"""Second-order jets in two variables: a value with its exact derivatives in (u, v).

A :class:`Jet` carries ``f, f_u, f_v, f_uu, f_uv, f_vv`` and propagates them through
``+ - * /``, powers and :func:`sqrt` by the chain and Leibniz rules, so that a formula
written for arrays (``curve.jacobian_coefficients``) also yields its derivatives, exact to
round-off, with no symbolic algebra and no finite differences. The Gauss assembly uses it
for ``J_u, J_v, J_uu, J_uv, J_vv``.

A component that is identically zero is stored as the integer 0 and skipped, so quantities
that depend on u only (everything before ``v`` enters) cost what plain arrays cost.
"""

from __future__ import annotations

import numpy as np

#: Names of the six components, in storage order.
COMPONENTS = ("f", "u", "v", "uu", "uv", "vv")
#: Index of the derivative of order (a, b) in (u, v).
INDEX = {(0, 0): 0, (1, 0): 1, (0, 1): 2, (2, 0): 3, (1, 1): 4, (0, 2): 5}


def _mul(a, b):
    if isinstance(a, int) and a == 0 or isinstance(b, int) and b == 0:
        return 0
    return a * b


def _add(*terms):
    out = None
    for t in terms:
        if isinstance(t, int) and t == 0:
            continue
        out = t if out is None else out + t
    return 0 if out is None else out


def _neg(a):
    return 0 if isinstance(a, int) and a == 0 else -a


class Jet:
    """A value and its first and second partial derivatives in (u, v).

    Parameters
    ----------
    f, fu, fv, fuu, fuv, fvv : ndarray or 0
        Value and derivatives (mutually broadcastable; the integer 0 means identically
        zero).
    """

    __slots__ = ("c",)
    __array_ufunc__ = None  # numpy defers to the reflected operators below

    def __init__(self, f, fu=0, fv=0, fuu=0, fuv=0, fvv=0):
        self.c = (f, fu, fv, fuu, fuv, fvv)

    @classmethod
    def _lift(cls, x) -> Jet:
        return x if isinstance(x, Jet) else cls(x)

    def __getitem__(self, index: int):
        return self.c[index]

    def _chain(self, d0, d1, d2) -> Jet:
        """``phi(self)`` given ``phi, phi', phi''`` at the value."""
        _, fu, fv, fuu, fuv, fvv = self.c
        return Jet(
            d0,
            _mul(d1, fu),
            _mul(d1, fv),
            _add(_mul(d2, _mul(fu, fu)), _mul(d1, fuu)),
            _add(_mul(d2, _mul(fu, fv)), _mul(d1, fuv)),
            _add(_mul(d2, _mul(fv, fv)), _mul(d1, fvv)),
        )

    def __add__(self, other) -> Jet:
        o = Jet._lift(other)
        return Jet(*(_add(a, b) for a, b in zip(self.c, o.c, strict=True)))

    __radd__ = __add__

    def __neg__(self) -> Jet:
        return Jet(*(_neg(a) for a in self.c))

    def __sub__(self, other) -> Jet:
        return self + (-Jet._lift(other))

    def __rsub__(self, other) -> Jet:
        return Jet._lift(other) + (-self)

    def __mul__(self, other) -> Jet:
        if not isinstance(other, Jet):
            return Jet(*(_mul(a, other) for a in self.c))
        f, fu, fv, fuu, fuv, fvv = self.c
        g, gu, gv, guu, guv, gvv = other.c
        return Jet(
            f * g,
            _add(_mul(fu, g), _mul(f, gu)),
            _add(_mul(fv, g), _mul(f, gv)),
            _add(_mul(fuu, g), _mul(2.0, _mul(fu, gu)), _mul(f, guu)),
            _add(_mul(fuv, g), _mul(fu, gv), _mul(fv, gu), _mul(f, guv)),
            _add(_mul(fvv, g), _mul(2.0, _mul(fv, gv)), _mul(f, gvv)),
        )

    __rmul__ = __mul__

    def reciprocal(self) -> Jet:
        inv = 1.0 / self.c[0]
        inv2 = inv * inv
        return self._chain(inv, -inv2, 2.0 * inv2 * inv)

    def __truediv__(self, other) -> Jet:
        if not isinstance(other, Jet):
            return self * (1.0 / other)
        return self * other.reciprocal()

    def __rtruediv__(self, other) -> Jet:
        return self.reciprocal() * other

    def __pow__(self, n) -> Jet:
        if n != 2:
            raise ValueError(f"Jet supports only the power 2, got {n!r}")
        return self * self

    def sqrt(self) -> Jet:
        root = np.sqrt(self.c[0])
        half = 0.5 / root
        return self._chain(root, half, -half / (2.0 * self.c[0]))

    def array(self, index: int, shape) -> np.ndarray:
        """Component ``index`` (see :data:`INDEX`) broadcast to ``shape``."""
        return np.broadcast_to(self.c[index], shape)


def sqrt(x):
    """Square root of an array or a :class:`Jet`."""
    return x.sqrt() if isinstance(x, Jet) else np.sqrt(x)
