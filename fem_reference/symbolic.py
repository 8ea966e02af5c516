"""Symbolic derivation of the region, its Jacobian and their exact parameter derivatives.

Everything here is derived with sympy from eq. (4) of the paper alone,

.. math:: s(u, v) = c - v^2 \\frac{r r'}{|c'|} T + v r \\sqrt{1 - (v r' / |c'|)^2} N,

and turned into vectorised numpy functions with :func:`sympy.lambdify`. Nothing is taken
from the engine (``ddbsc``); no finite differences are used.

Write ``s = c + f(c', r, r', v)``. Because the skeleton and the radius are linear in the
control disks, the Jacobian column of disk ``i`` is

.. math:: J_i = A_0 N_i(u) + A_1 N_i'(u),

with ``A_0 = ds/d(c, r)`` and ``A_1 = ds/d(c', r')`` (2 x 3 each, columns x, y, r).
A parameter derivative of ``J_i`` keeps this form with more terms,
``d^a/du^a d^b/dv^b J_i = sum_m B_m N_i^(m)(u)``: the total u-derivative of a term
``B N_i^(m)`` is ``(D_u B) N_i^(m) + B N_i^(m+1)``, where ``D_u`` differentiates through the
chain ``c' -> c'', c'' -> c''', r -> r', r' -> r'', r'' -> r'''``; the v-derivative only
acts on ``B``. This gives ``J_u``, ``J_uu``, ``J_uv``, ... in closed form.

The numeric functions take the arguments :data:`ARGUMENTS`, each an array (broadcast
together), and return arrays of shape ``broadcast_shape + (...)``.
"""

from __future__ import annotations

from collections.abc import Callable
from functools import cache

import numpy as np
import sympy as sp

#: Names of the arguments of every lambdified function, in order.
ARGUMENTS = ("c1x", "c1y", "c2x", "c2y", "c3x", "c3y", "r0", "r1", "r2", "r3", "v")

#: Parameter derivatives of J available, as sequences of the directions differentiated.
DERIVATIVES = {
    "J": (),
    "Ju": ("u",),
    "Jv": ("v",),
    "Juu": ("u", "u"),
    "Juv": ("u", "v"),
    "Jvv": ("v", "v"),
}

_SYM = sp.symbols(ARGUMENTS, real=True)
c1x, c1y, c2x, c2y, c3x, c3y, r0, r1, r2, r3, v = _SYM
# Total u-derivative: d/du of each symbol. c3 and r3 have no successor, so D_u may only be
# applied to expressions that do not contain them (checked in _du).
_CHAIN = {c1x: c2x, c1y: c2y, c2x: c3x, c2y: c3y, r0: r1, r1: r2, r2: r3}


def _offset() -> sp.Matrix:
    """``f = s - c`` of eq. (4) as a 2-vector in ``(c', r, r', v)``."""
    a = sp.sqrt(c1x**2 + c1y**2)  # no Abs: keeps complex-step differentiation possible
    t = sp.Matrix([c1x, c1y]) / a
    n = sp.Matrix([-t[1], t[0]])
    root = sp.sqrt(1 - (v * r1 / a) ** 2)
    return -(v**2) * r0 * r1 / a * t + v * r0 * root * n


def _du(expr):
    """Total u-derivative of a sympy expression or matrix (see module docstring)."""
    if isinstance(expr, sp.MatrixBase):
        return expr.applyfunc(_du)
    expr = sp.sympify(expr)
    if expr.has(c3x) or expr.has(c3y) or expr.has(r3):
        raise ValueError("D_u of an expression with third derivatives needs fourth ones")
    return sum((expr.diff(s) * ds for s, ds in _CHAIN.items()), sp.Integer(0))


def _dv(expr):
    return expr.diff(v)


def _jacobian_terms() -> list[sp.Matrix]:
    """Coefficients ``[A0, A1]`` of ``J_i = A0 N_i + A1 N_i'``."""
    f = _offset()
    a0 = sp.Matrix([[1, 0, sp.diff(f[0], r0)], [0, 1, sp.diff(f[1], r0)]])
    a1 = sp.Matrix([[sp.diff(f[k], c1x), sp.diff(f[k], c1y), sp.diff(f[k], r1)] for k in range(2)])
    return [a0, a1]


def _apply(terms: list[sp.Matrix], direction: str) -> list[sp.Matrix]:
    """Differentiate ``sum_m B_m N^(m)`` once in ``direction`` ('u' or 'v')."""
    if direction == "v":
        return [b.applyfunc(_dv) for b in terms]
    out = [sp.zeros(2, 3) for _ in range(len(terms) + 1)]
    for m, b in enumerate(terms):
        out[m] += _du(b)
        out[m + 1] += b
    return out


def _lambdify(exprs: list) -> Callable:
    """Vectorised numpy function of :data:`ARGUMENTS` returning ``(..., len(exprs))``."""
    raw = sp.lambdify(_SYM, exprs, modules="numpy", cse=True)

    def func(*args):
        args = np.broadcast_arrays(*args)
        shape = args[0].shape
        dtype = np.result_type(*args, float)
        values = raw(*args)
        out = np.empty(shape + (len(exprs),), dtype=dtype)
        for k, value in enumerate(values):
            out[..., k] = value
        return out

    return func


@cache
def jacobian_coefficients(name: str):
    """Numeric coefficients of a parameter derivative of the Jacobian.

    Parameters
    ----------
    name : str
        A key of :data:`DERIVATIVES` ("J", "Ju", "Jv", "Juu", "Juv", "Jvv").

    Returns
    -------
    callable
        ``func(c1x, c1y, c2x, c2y, c3x, c3y, r0, r1, r2, r3, v)`` returning an array of shape
        ``(..., m, 2, 3)``: ``B_m`` with ``d J_i = sum_m B_m N_i^(m)(u)``, column ``k`` of
        ``B_m`` multiplying coordinate ``k`` (x, y, r) of disk ``i``.
    int
        The number ``m`` of terms (highest basis derivative used plus one).
    """
    terms = _jacobian_terms()
    for direction in DERIVATIVES[name]:
        terms = _apply(terms, direction)
    flat = [b[i, k] for b in terms for i in range(2) for k in range(3)]
    func = _lambdify(flat)
    nterms = len(terms)

    def coefficients(*args):
        out = func(*args)
        return out.reshape(out.shape[:-1] + (nterms, 2, 3))

    return coefficients, nterms


#: Parameter derivatives of the region itself available from :func:`offset_derivatives`.
REGION_DERIVATIVES = ("s", "su", "sv", "suu", "suv", "svv")


@cache
def offset_derivatives():
    """Numeric ``f = s - c`` and its u/v derivatives up to second order.

    Returns
    -------
    callable
        ``func(*ARGUMENTS)`` returning ``(..., 6, 2)``: ``f, f_u, f_v, f_uu, f_uv, f_vv`` in
        the order of :data:`REGION_DERIVATIVES`. Add ``c, c', 0, c'', 0, 0`` to get the
        derivatives of ``s``.
    """
    f = _offset()
    fu = _du(f)
    fv = f.applyfunc(_dv)
    fuu = _du(fu)
    fuv = fu.applyfunc(_dv)
    fvv = fv.applyfunc(_dv)
    flat = [g[k] for g in (f, fu, fv, fuu, fuv, fvv) for k in range(2)]
    func = _lambdify(flat)

    def derivatives(*args):
        out = func(*args)
        return out.reshape(out.shape[:-1] + (6, 2))

    return derivatives


# -- second parameter derivatives of the region (the geometric stiffness) ---------------------
#: Second parameter derivatives of the region available from :func:`hessian_coefficients`:
#: the name of the region derivative ``D s`` whose Hessian in ``p`` is wanted, and ``D``.
SECOND_DERIVATIVES = {
    "s": (),
    "su": ("u",),
    "sv": ("v",),
    "suu": ("u", "u"),
    "suv": ("u", "v"),
    "svv": ("v", "v"),
}

# The local jet variables that s depends on, by (basis derivative m, coordinate k): disk i's
# coordinate k enters c^(m) (k = x, y) or r^(m) (k = r) with the factor N_i^(m). The
# position c = c^(0) enters s linearly (s = c + f), so it has no second derivatives: None.
_JET = {
    (0, 0): None,
    (0, 1): None,
    (0, 2): r0,
    (1, 0): c1x,
    (1, 1): c1y,
    (1, 2): r1,
}


def _is_zero_matrix(matrix: sp.Matrix) -> bool:
    return all(sp.sympify(e) == 0 for e in matrix)


def _hessian_base() -> dict[tuple[int, int], sp.Matrix]:
    """``d^2 s / dp_(i,k) dp_(j,l) = sum_(m,n) C_mn[a, 3k + l] N_i^(m) N_j^(n)``, m, n in {0, 1}.

    ``C_mn[a, 3k + l] = d^2 f_a / dq_(m,k) dq_(n,l)`` with the jet variables of ``_JET``.
    """
    f = _offset()
    out = {}
    for m in (0, 1):
        for n in (0, 1):
            c = sp.zeros(2, 9)
            for k in range(3):
                for ll in range(3):
                    qa, qb = _JET[m, k], _JET[n, ll]
                    if qa is None or qb is None:
                        continue
                    for a in range(2):
                        c[a, 3 * k + ll] = sp.diff(f[a], qa, qb)
            if not _is_zero_matrix(c):
                out[m, n] = c
    return out


def _apply_pairs(terms: dict, direction: str) -> dict:
    """Differentiate ``sum_(m,n) C_mn N_i^(m) N_j^(n)`` once in ``direction`` ('u' or 'v').

    The total u-derivative of ``C N_i^(m) N_j^(n)`` is
    ``(D_u C) N_i^(m) N_j^(n) + C N_i^(m+1) N_j^(n) + C N_i^(m) N_j^(n+1)``.
    """
    if direction == "v":
        out = {key: c.applyfunc(_dv) for key, c in terms.items()}
        return {key: c for key, c in out.items() if not _is_zero_matrix(c)}
    out: dict = {}
    for (m, n), c in terms.items():
        for key, value in (((m, n), _du(c)), ((m + 1, n), c), ((m, n + 1), c)):
            out[key] = out[key] + value if key in out else value
    return {key: c for key, c in out.items() if not _is_zero_matrix(c)}


@cache
def hessian_coefficients(name: str):
    """Numeric coefficients of the second parameter derivative of ``s`` or of one of its
    (u, v)-derivatives.

    With ``D`` the derivative named by ``name`` (a key of :data:`SECOND_DERIVATIVES`),

    .. math:: D \\frac{\\partial^2 s}{\\partial p_{i,k} \\partial p_{j,l}}
        = \\sum_{(m, n)} C_{mn}[:, k, l]\\, N_i^{(m)}(u)\\, N_j^{(n)}(u),

    where ``k, l`` are the coordinates (x, y, r) of disks ``i`` and ``j``. The base case
    ``C_mn = d^2 f / dq_m dq_n`` (``f = s - c`` of eq. 4, ``q`` the jet variables
    ``r, c', r'`` that multiply ``N`` or ``N'``) is derived with sympy; ``D_u`` and ``D_v``
    act as in :func:`jacobian_coefficients`, the u-derivative of the two basis factors
    giving the terms ``(m + 1, n)`` and ``(m, n + 1)``.

    Parameters
    ----------
    name : str
        ``"s", "su", "sv", "suu", "suv"`` or ``"svv"``.

    Returns
    -------
    callable
        ``func(*ARGUMENTS)`` returning an array of shape ``(..., P, 2, 3, 3)``: ``C_mn`` for
        the ``P`` pairs.
    tuple of (int, int)
        The ``P`` pairs ``(m, n)`` of basis derivatives, in the order of the output.
    """
    if name not in SECOND_DERIVATIVES:
        raise ValueError(f"name must be one of {tuple(SECOND_DERIVATIVES)}, got {name!r}")
    terms = _hessian_base()
    for direction in SECOND_DERIVATIVES[name]:
        terms = _apply_pairs(terms, direction)
    pairs = tuple(sorted(terms))
    flat = [terms[key][a, j] for key in pairs for a in range(2) for j in range(9)]
    func = _lambdify(flat)
    npairs = len(pairs)

    def coefficients(*args):
        out = func(*args)
        return out.reshape(out.shape[:-1] + (npairs, 2, 3, 3))

    return coefficients, pairs


# -- intrinsic measures of the skeleton (the rest-shape energy) -------------------------------
#: Arguments of :func:`skeleton_measures`: the first and second u-derivatives of c.
SKELETON_ARGUMENTS = ("c1x", "c1y", "c2x", "c2y")


@cache
def skeleton_measures():
    """Speed ``a = |c'|`` and signed curvature ``kappa = (c' x c'') / |c'|^3`` with their exact
    gradients and Hessians in ``(c'_x, c'_y, c''_x, c''_y)``.

    Returns
    -------
    callable
        ``func(c1x, c1y, c2x, c2y)`` returning ``(a, kappa)``, each a tuple
        ``(value (...), gradient (..., 4), hessian (..., 4, 4))`` in the order of
        :data:`SKELETON_ARGUMENTS`.
    """
    variables = (c1x, c1y, c2x, c2y)
    speed = sp.sqrt(c1x**2 + c1y**2)  # no Abs: complex steps go through
    curvature = (c1x * c2y - c1y * c2x) / (c1x**2 + c1y**2) ** sp.Rational(3, 2)
    funcs = []
    for quantity in (speed, curvature):
        grad = [sp.diff(quantity, x) for x in variables]
        hess = [sp.diff(quantity, x, y) for x in variables for y in variables]
        funcs.append(sp.lambdify(variables, [quantity, *grad, *hess], modules="numpy", cse=True))

    def measures(*args):
        args = np.broadcast_arrays(*args)
        shape = args[0].shape
        dtype = np.result_type(*args, float)
        out = []
        for func in funcs:
            values = np.empty(shape + (21,), dtype=dtype)
            for k, value in enumerate(func(*args)):
                values[..., k] = value
            out.append((values[..., 0], values[..., 1:5], values[..., 5:].reshape(shape + (4, 4))))
        return tuple(out)

    return measures
