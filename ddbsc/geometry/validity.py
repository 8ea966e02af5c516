"""One answer to "is this state a curve?", for the time step, the solvers, studies and export.

A state ``p`` (one strand or a batch) is valid when its coordinates are finite (and below
:data:`~ddbsc.geometry.curve.MAX_COORDINATE`), every radius is positive and the envelope of eq. (4)
exists everywhere: ``|r'(u)| < |c'(u)|`` on the whole domain, not only at sample points.
This is exactly what :class:`~ddbsc.geometry.curve.DiskBSpline` accepts, so a state the step took
can always be turned into a curve (and exported).

The envelope test is fast for the common case: on a knot span ``g = |c'|^2 - r'^2`` is a
polynomial of degree ``2 (degree - 1)``, positive where all its Bernstein coefficients
are. A compiled kernel computes those coefficients for every strand and span; only a
strand with a coefficient that is not clearly positive goes through the curve's full check
(:meth:`DiskBSpline.check_region`, which subdivides), which also writes the message.
"""

from __future__ import annotations

import numpy as np

from ..errors import CurveError
from ..jit import NUMBA_CACHE
from .bspline import basis_derivatives
from .curve import MAX_COORDINATE, DiskBSpline, bernstein_matrix

try:
    import numba
except ImportError:  # pragma: no cover - numba is a core dependency
    numba = None

#: The tangent counts as zero below this fraction of the curve's size (as in
#: :meth:`DiskBSpline.check_region`).
TANGENT_FLOOR = 1e-12
#: A Bernstein coefficient below this fraction of the span's largest ``|g|`` sends the
#: strand to the full check.
MARGIN = 1e-10
#: Halvings of a span whose coefficients are not all clearly positive before the strand
#: goes to the full check: a strand that bends fast within a span has Bernstein
#: coefficients of ``|c'|^2`` far below its values, and the full check costs about 0.3 ms.
MAX_HALVINGS = 6


def _margins(disks, first, dbasis, binv, flagged):
    """Flag the strands where a Bernstein coefficient of ``g = |c'|^2 - r'^2`` on some span is
    not clearly positive; returns how many.

    Clearly: above ``(TANGENT_FLOOR size)^2`` (``size``: the strand's extent), which bounds
    ``|c'|`` away from the curve's zero-tangent test, and above ``MARGIN`` times the span's
    largest ``|g|``, far above the round-off of the coefficients.
    """
    n_strands, n_disks, _ = disks.shape
    spans, nodes, m1 = dbasis.shape
    g = np.empty(nodes)
    stack = np.empty((MAX_HALVINGS + 2, nodes))
    depths = np.empty(MAX_HALVINGS + 2, dtype=np.int64)
    count = 0
    for s in range(n_strands):
        lo_x = hi_x = disks[s, 0, 0]
        lo_y = hi_y = disks[s, 0, 1]
        r_max = disks[s, 0, 2]
        for i in range(n_disks):
            lo_x, hi_x = min(lo_x, disks[s, i, 0]), max(hi_x, disks[s, i, 0])
            lo_y, hi_y = min(lo_y, disks[s, i, 1]), max(hi_y, disks[s, i, 1])
            r_max = max(r_max, disks[s, i, 2])
        size = max(max(hi_x - lo_x, hi_y - lo_y), r_max)
        floor = (TANGENT_FLOOR * size) ** 2
        flagged[s] = False
        for j in range(spans):
            for k in range(nodes):
                x = y = r = 0.0
                for b in range(m1):
                    w = dbasis[j, k, b]
                    x += w * disks[s, first[j] + b, 0]
                    y += w * disks[s, first[j] + b, 1]
                    r += w * disks[s, first[j] + b, 2]
                g[k] = x * x + y * y - r * r
            scale = 0.0
            for k in range(nodes):
                scale = max(scale, abs(g[k]))
            bound = max(floor, MARGIN * scale)
            for k in range(nodes):
                c = 0.0
                for q in range(nodes):
                    c += binv[k, q] * g[q]
                stack[0, k] = c
            if not _above(stack, depths, bound):
                flagged[s] = True
                count += 1
                break
    return count


def _above(stack, depths, bound) -> bool:
    """Whether the polynomial with Bernstein coefficients ``stack[0]`` stays above
    ``bound`` on its interval, proved by its coefficients, or by those of its halves (de
    Casteljau) where not, down to :data:`MAX_HALVINGS` halvings. False where a piece end is
    not above (the value itself is not) or the pieces do not tell."""
    nodes = stack.shape[1]
    top = 0
    depths[0] = 0
    while top >= 0:
        piece, depth = top, depths[top]
        top -= 1
        low = stack[piece, 0]
        for k in range(nodes):
            low = min(low, stack[piece, k])
        if low > bound:  # also False for nan
            continue
        if not (stack[piece, 0] > bound and stack[piece, nodes - 1] > bound):
            return False
        if depth == MAX_HALVINGS:
            return False
        # halve in place: the left half goes to piece, the right one to piece + 1
        right = piece + 1
        for k in range(nodes):
            stack[right, k] = stack[piece, k]
        for k in range(1, nodes):  # level k of de Casteljau at 1/2, in place
            for i in range(nodes - k):
                stack[right, i] = 0.5 * (stack[right, i] + stack[right, i + 1])
            stack[piece, k] = stack[right, 0]
        depths[piece] = depths[right] = depth + 1
        top = right
    return True


if numba:
    _above = numba.njit(cache=NUMBA_CACHE, error_model="numpy")(_above)
_margins_compiled = (
    numba.njit(cache=NUMBA_CACHE, error_model="numpy")(_margins) if numba else _margins
)


def _plain(p, limit) -> bool:
    """True if every coordinate is finite and at most ``limit`` in size, and every radius
    (``p[2::3]``) positive: the usual state, in one pass (the messages for the others come
    from the numpy checks of :meth:`StateCheck.problem`)."""
    for i in range(p.size):
        x = p[i]
        if not (abs(x) <= limit):  # also false for nan
            return False
        if i % 3 == 2 and not x > 0.0:
            return False
    return True


_plain_compiled = numba.njit(cache=NUMBA_CACHE, error_model="numpy")(_plain) if numba else None


class StateCheck:
    """Tell whether coordinates are a valid curve, or a batch of them, and what is wrong.

    Parameters
    ----------
    knots : ndarray, shape (N + degree + 1,)
    degree : int
    strands : int, default 1
        Number of strands stacked in the coordinates (they share knots and degree).

    Examples
    --------
    >>> import numpy as np
    >>> from ddbsc import DiskBSpline
    >>> from ddbsc.geometry.validity import StateCheck
    >>> curve = DiskBSpline([[0, 0, 0.1], [1, 0.2, 0.1], [2, 0, 0.1], [3, 0, 0.1]])
    >>> check = StateCheck(curve.knots, curve.degree)
    >>> check.problem(curve.p) is None
    True
    >>> p = curve.p.copy(); p[5] = -0.1
    >>> check.problem(p)
    'radius of disk 1 reached -0.1 <= 0'
    """

    def __init__(self, knots: np.ndarray, degree: int, strands: int = 1):
        self.knots, self.degree, self.strands = np.asarray(knots, float), int(degree), strands
        self.n_disks = self.knots.size - self.degree - 1
        m = 2 * (self.degree - 1)
        breaks = np.unique(self.knots)
        lo, width = breaks[:-1], np.diff(breaks)
        tau = (np.arange(m + 1) + 0.5) / (m + 1)
        u = lo[:, None] + width[:, None] * tau
        span, ders = basis_derivatives(self.knots, self.degree, u, 1)
        self._first = np.ascontiguousarray(span[:, 0] - self.degree)
        self._dbasis = np.ascontiguousarray(ders[..., 1, :])  # (spans, m + 1, degree + 1)
        self._binv = np.ascontiguousarray(np.linalg.inv(bernstein_matrix(m)))

    def _name(self, i: int) -> str:
        n = self.n_disks
        return f"disk {i}" if self.strands == 1 else f"disk {i % n} of strand {i // n}"

    def problem(self, p: np.ndarray) -> str | None:
        """What makes ``p`` (shape (S 3N,)) not a curve, or None if it is one."""
        p = np.asarray(p, dtype=float)
        # the usual state in one compiled pass (three numpy ones cost 1.1x on one strand's
        # alpha step); the numpy checks name what is wrong otherwise
        if not (_plain_compiled is not None and p.ndim == 1 and _plain_compiled(p, MAX_COORDINATE)):
            wrong = self._coordinate_problem(p)
            if wrong is not None:
                return wrong
        disks = np.ascontiguousarray(p.reshape(-1, self.n_disks, 3))
        flagged = np.zeros(disks.shape[0], dtype=np.bool_)
        if _margins_compiled(disks, self._first, self._dbasis, self._binv, flagged) == 0:
            return None
        for s in np.flatnonzero(flagged):  # not clearly valid: the curve's full check
            try:
                DiskBSpline.construct_fast(disks[s], self.degree, self.knots).check_region()
            except CurveError as err:
                strand = f"strand {s}: " if self.strands > 1 else ""
                return f"region lost: {strand}{err}"
        return None

    def _coordinate_problem(self, p: np.ndarray) -> str | None:
        """A non-finite coordinate, a radius <= 0 or a coordinate beyond MAX_COORDINATE."""
        if not np.all(np.isfinite(p)):
            bad = np.flatnonzero(~np.isfinite(p))[0]
            return f"non-finite coordinate {'xyr'[bad % 3]} of {self._name(bad // 3)}"
        radii = p[2::3]
        if np.any(radii <= 0):
            i = int(np.argmin(radii))
            return f"radius of {self._name(i)} reached {radii[i]:.3g} <= 0"
        big = np.flatnonzero(np.abs(p) > MAX_COORDINATE)
        if big.size:
            return f"a coordinate of {self._name(big[0] // 3)} passed {MAX_COORDINATE:g}"
        return None

    def check(self, p: np.ndarray) -> None:
        """Raise :class:`CurveError` with :meth:`problem`'s message if ``p`` is not a curve."""
        problem = self.problem(p)
        if problem is not None:
            raise CurveError(problem)
