"""Write ``ddbsc/assembly/tangent_code.py``: the pointwise Hessian behind the tangent stiffness.

The elastic force is ``K(p) p``; its derivative, the tangent stiffness, is
``H = K + G`` with the geometric part ``G`` from the second derivatives of s in p
(``docs/math.md``, "Linearisation"). At one quadrature point, s and its (u, v)-derivatives
depend on the control disks only through the local jet
``X = (c', c'', c''', r, r', r'', r''')`` at that u, so ``G``'s contribution there is
``T^T (d^2 Lambda / dX^2) T`` with ``T`` the basis-derivative table and

    Lambda(X) = sum_J lambda_J . (D_J s)(X),   J in {1, u, v, uu, uv, vv},

where ``lambda_J = w_J D_J s`` are held fixed (``w_J`` the weighted density of the term;
``lambda_1`` a distributed load for the load stiffness). This script derives
``d^2 Lambda / dX^2`` with sympy from eq. (4) alone and writes it as straight-line code.

Because Lambda is invariant when the plane and the lambdas rotate together, the code works
in the frame where ``c' = (a, 0)`` (``a > 0``): ``y1 = 0`` is substituted after
differentiating, which shortens the expressions several times. The kernels rotate in and
out (``ddbsc.assembly.integrands.lambda_hessian``).

Run from the repository root (about 30 s)::

    .venv/bin/python tools/generate_tangent.py

and commit the result. The tests hold the generated code to an independent derivation
(complex steps through the jets of ``integrands``) and to differences of ``K(p) p``.
"""

from __future__ import annotations

import sys
from pathlib import Path

import sympy as sp
from sympy.printing.pycode import PythonCodePrinter

OUT = Path(__file__).resolve().parent.parent / "ddbsc" / "assembly" / "tangent_code.py"

#: The local jet, in the order of the kernels' (basis order i, coordinate c) table: index
#: 3 i + c for c in (x, y, r); c itself (i = 0, c in x, y) does not enter.
VARIABLES = {
    "x1": 3,
    "y1": 4,
    "r0": 2,
    "r1": 5,
    "x2": 6,
    "y2": 7,
    "r2": 8,
    "x3": 9,
    "y3": 10,
    "r3": 11,
}
#: (u-order, v-order) of each lambda pair, in the order of the ``lam`` argument.
DERIVATIVES = ((0, 0), (1, 0), (0, 1), (2, 0), (1, 1), (0, 2))


class _Printer(PythonCodePrinter):
    """Plain arithmetic that numba and numpy both run: powers as products, sqrt of numpy."""

    def _print_Pow(self, expr, rational=False):
        base, exp = expr.as_base_exp()
        b = self.parenthesize(base, 100)
        if exp.is_Integer and 1 <= abs(int(exp)) <= 8:
            n = abs(int(exp))
            prod = " * ".join([b] * n)
            return f"({prod})" if exp > 0 else f"(1.0 / ({prod}))"
        if exp == sp.Rational(1, 2):
            return f"np.sqrt({self._print(base)})"
        if exp == -sp.Rational(1, 2):
            return f"(1.0 / np.sqrt({self._print(base)}))"
        if exp.is_Rational and exp.q == 2:
            n = abs(int(exp.p))
            root = f"np.sqrt({self._print(base)})"
            prod = " * ".join([root] * n)
            return f"({prod})" if exp > 0 else f"(1.0 / ({prod}))"
        raise ValueError(f"unexpected power {expr}")

    def _print_Float(self, expr):
        return repr(float(expr))

    def _print_Rational(self, expr):
        return f"({float(expr.p)} / {float(expr.q)})"

    def _print_Integer(self, expr):
        return f"{float(expr)}"


def derive(load_only: bool = False):
    """The entries of ``d^2 Lambda / dX^2`` (upper triangle) and their expressions; with
    ``load_only`` for ``lambda_1`` alone (a distributed load, no stiffness terms: the other
    lambdas zero), which involves only c', r and r'."""
    u, v = sp.symbols("u v", real=True)
    x1 = sp.Symbol("x1", positive=True)
    y1, x2, y2, x3, y3, r0, r1, r2, r3 = sp.symbols("y1 x2 y2 x3 y3 r0 r1 r2 r3", real=True)
    lam = sp.symbols("l0:12", real=True)
    # The skeleton and radius near the point as their Taylor polynomials in u.
    cx = x1 * u + x2 * u**2 / 2 + x3 * u**3 / 6
    cy = y1 * u + y2 * u**2 / 2 + y3 * u**3 / 6
    r = r0 + r1 * u + r2 * u**2 / 2 + r3 * u**3 / 6
    dcx, dcy, dr = sp.diff(cx, u), sp.diff(cy, u), sp.diff(r, u)
    a = sp.sqrt(dcx**2 + dcy**2)
    tx, ty = dcx / a, dcy / a
    root = sp.sqrt(1 - (v * dr / a) ** 2)
    sx = cx - v**2 * r * dr / a * tx + v * r * root * (-ty)
    sy = cy - v**2 * r * dr / a * ty + v * r * root * tx
    big_lambda = 0
    for k, (p, q) in enumerate(DERIVATIVES[:1] if load_only else DERIVATIVES):
        dsx, dsy = sx, sy
        if p:
            dsx, dsy = sp.diff(dsx, u, p), sp.diff(dsy, u, p)
        if q:
            dsx, dsy = sp.diff(dsx, v, q), sp.diff(dsy, v, q)
        big_lambda += lam[2 * k] * dsx + lam[2 * k + 1] * dsy
    big_lambda = big_lambda.subs(u, 0)
    symbols = {"x1": x1, "y1": y1, "r0": r0, "r1": r1, "x2": x2, "y2": y2, "r2": r2}
    symbols |= {"x3": x3, "y3": y3, "r3": r3}
    names = list(VARIABLES)
    entries, exprs = [], []
    for i, a_name in enumerate(names):
        for b_name in names[i:]:
            e = sp.diff(big_lambda, symbols[a_name], symbols[b_name]).subs(y1, 0)
            if load_only and e == 0:
                continue
            entries.append((VARIABLES[a_name], VARIABLES[b_name]))
            exprs.append(e)
    return entries, exprs


#: The variables of the rest-shape terms: c', c'', r, r' in the (order, coordinate) table.
REST_VARIABLES = {"x1": 3, "y1": 4, "x2": 6, "y2": 7, "r0": 2, "r1": 5}


def derive_rest():
    """Energy, gradient and Hessian of the rest-shape terms at one u-point.

    ``w_s/2 (a - a0)^2 + w_r/2 (r - r0b)^2 + w_b/2 a0^4 (kappa - k0)^2 + w_g/2 (r' - r1b)^2``
    with ``a = |c'|``, ``kappa = (c' x c'') / a^3``; in the frame where ``c' = (x1, 0)``.
    """
    x1 = sp.Symbol("x1", positive=True)
    y1, x2, y2, r0, r1 = sp.symbols("y1 x2 y2 r0 r1", real=True)
    a0, k0, rb0, rb1, ws, wr, wb, wg = sp.symbols("a0 k0 rb0 rb1 ws wr wb wg", real=True)
    a = sp.sqrt(x1**2 + y1**2)
    kappa = (x1 * y2 - y1 * x2) / a**3
    energy = (
        ws / 2 * (a - a0) ** 2
        + wr / 2 * (r0 - rb0) ** 2
        + wb / 2 * a0**4 * (kappa - k0) ** 2
        + wg / 2 * (r1 - rb1) ** 2
    )
    symbols = {"x1": x1, "y1": y1, "x2": x2, "y2": y2, "r0": r0, "r1": r1}
    names = list(REST_VARIABLES)
    gradient = [(REST_VARIABLES[n], sp.diff(energy, symbols[n]).subs(y1, 0)) for n in names]
    hessian = []
    for i, a_name in enumerate(names):
        for b_name in names[i:]:
            e = sp.diff(energy, symbols[a_name], symbols[b_name]).subs(y1, 0)
            hessian.append(((REST_VARIABLES[a_name], REST_VARIABLES[b_name]), e))
    return energy.subs(y1, 0), gradient, hessian


def _body(exprs, emit) -> list[str]:
    """CSE of ``exprs`` and the lines that assign them (``emit(k, text)`` per expression)."""
    replacements, reduced = sp.cse(exprs, symbols=sp.numbered_symbols("t"), optimizations="basic")
    printer = _Printer()
    lines = [f"    {sym} = {printer.doprint(expr)}" for sym, expr in replacements]
    for k, expr in enumerate(reduced):
        lines.extend(emit(k, printer.doprint(expr)))
    return lines


def _hessian_body(entries, exprs) -> str:
    def hessian_line(k, text):
        i, j = entries[k]
        out = [f"    h = {text}", f"    out[{i}, {j}] += h"]
        return out + ([f"    out[{j}, {i}] += h"] if i != j else [])

    return "\n".join(_body(exprs, hessian_line))


def write(entries, exprs, load_entries, load_exprs) -> str:
    body = _hessian_body(entries, exprs)
    load_body = _hessian_body(load_entries, load_exprs)
    energy, gradient, hessian = derive_rest()
    rest_exprs = [energy] + [e for _, e in gradient] + [e for _, e in hessian]

    def rest_line(k, text):
        if k == 0:
            return [f"    energy = {text}"]
        if k <= len(gradient):
            return [f"    grad[{gradient[k - 1][0]}] = {text}"]
        i, j = hessian[k - 1 - len(gradient)][0]
        out = [f"    h = {text}", f"    hess[{i}, {j}] = h"]
        return out + ([f"    hess[{j}, {i}] = h"] if i != j else [])

    rest_body = "\n".join(_body(rest_exprs, rest_line))
    header = f'''"""Generated by ``tools/generate_tangent.py`` with sympy: do not edit.

:func:`rotated_rest_terms`: the rest-shape terms at one u-point.
:func:`rotated_lambda_hessian` (from eq. (4)) adds ``d^2 Lambda / dX^2`` (see the
generator) to ``out`` (12, 12), indexed 3 i + c by basis order i and coordinate c
(x, y, r), in the frame where ``c' = (x1, 0)``. ``lam`` (12,) holds the lambda pairs of D_J s for
J = {", ".join(f"({p}, {q})" for p, q in DERIVATIVES)} (u-order, v-order).
:func:`rotated_load_hessian`: the same for a load ``(l0, l1)`` alone (the other lambdas zero).
Excluded from ruff (generated).
"""

from __future__ import annotations

import numpy as np

from ..jit import register_jitable


@register_jitable
def rotated_lambda_hessian(x1, r0, r1, x2, y2, r2, x3, y3, r3, v, lam, out):
    l0, l1, l2, l3, l4, l5, l6, l7, l8, l9, l10, l11 = (
        lam[0], lam[1], lam[2], lam[3], lam[4], lam[5],
        lam[6], lam[7], lam[8], lam[9], lam[10], lam[11],
    )
'''
    load = """


@register_jitable
def rotated_load_hessian(x1, r0, r1, v, l0, l1, out):
"""
    rest = '''


@register_jitable
def rotated_rest_terms(x1, x2, y2, r0, r1, a0, k0, rb0, rb1, ws, wr, wb, wg, grad, hess):
    """Energy of the rest-shape terms at one u-point (returned), their gradient into ``grad``
    (12,) and Hessian into ``hess`` (12, 12) (set, not added), in the frame where
    ``c' = (x1, 0)``; see ``derive_rest`` in the generator."""
'''
    return header + body + load + load_body + rest + rest_body + "\n    return energy\n"


def main() -> int:
    entries, exprs = derive()
    text = write(entries, exprs, *derive(load_only=True))
    OUT.write_text(text)
    print(f"wrote {OUT} ({text.count(chr(10))} lines)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
