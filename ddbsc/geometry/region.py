"""The region as geometry: the closed outline with end caps, and a triangulated mesh.

Eq. (4) leaves out the two end caps of eq. (2); the dynamics ignore them, but a picture
or an exported file should show the whole stroke, so both are added back here as arcs
of the end disks.
"""

from __future__ import annotations

import numbers

import numpy as np

from ..errors import ParameterError
from .curve import DiskBSpline

#: Most samples or grid nodes one outline or mesh may have (a larger one exhausts memory).
MAX_SAMPLES = 10**7


def _check(curve, **counts: tuple[object, int]) -> None:
    """Refuse what is not a curve, and counts that are not whole numbers >= their least."""
    if not isinstance(curve, DiskBSpline):
        raise ParameterError(f"curve must be a DiskBSpline, got {type(curve).__name__}")
    total = 1
    for name, (value, least) in counts.items():
        if not (isinstance(value, numbers.Integral) and not isinstance(value, bool)):
            raise ParameterError(f"{name} must be a whole number, got {value!r:.40}")
        if value < least:
            raise ParameterError(f"{name} must be >= {least}, got {value}")
        total *= int(value)
        if total > MAX_SAMPLES:
            raise ParameterError(f"at most {MAX_SAMPLES} samples, got {name} = {value}")


def _end_frame(curve: DiskBSpline, u: float):
    d = curve._derivatives(np.array([u]), 1)[0]
    c, dc, r, dr = d[0, :2], d[1, :2], d[0, 2], d[1, 2]
    a = np.hypot(*dc)
    t = dc / a
    n = np.array([-t[1], t[0]])
    # Angle, in the (T, N) frame, of the envelope point v = +1 on the end circle.
    phi = np.arctan2(np.sqrt(1.0 - (dr / a) ** 2), -dr / a)
    return c, r, t, n, phi


def _arc(c, r, t, n, angles):
    return c + r * (np.cos(angles)[:, None] * t + np.sin(angles)[:, None] * n)


def end_caps(curve: DiskBSpline, n_arc: int = 32):
    """Arcs of the two end disks that eq. (4) leaves out.

    Returns
    -------
    start, end : ndarray, shape (n_arc, 2)
        ``start`` runs from the ``v = -1`` side to the ``v = +1`` side around ``u_min``;
        ``end`` from ``v = +1`` to ``v = -1`` around ``u_max``.
    """
    u0, u1 = curve.domain
    c, r, t, n, phi = _end_frame(curve, u1)
    end = _arc(c, r, t, n, phi * np.linspace(1.0, -1.0, n_arc))
    c, r, t, n, phi = _end_frame(curve, u0)
    start = _arc(c, r, t, n, -phi - np.linspace(0.0, 1.0, n_arc) * (2 * np.pi - 2 * phi))
    return start, end


def outline(curve: DiskBSpline, n_u: int = 200, n_arc: int = 32) -> np.ndarray:
    """Closed outline of the whole stroke: both envelope sides and the two end caps.

    Parameters
    ----------
    curve : DiskBSpline
    n_u : int
        Samples along each envelope side (at least 2).
    n_arc : int
        Samples on each end cap (at least 2).

    Returns
    -------
    ndarray, shape (2 n_u + 2 n_arc - 4, 2)
        Counter-clockwise polygon for a curve whose normal points left; the first point is
        not repeated at the end.

    Raises
    ------
    ParameterError
        For counts that are not whole numbers >= 2, or more than :data:`MAX_SAMPLES`.
    """
    _check(curve, n_u=(n_u, 2), n_arc=(n_arc, 2))
    u = np.linspace(*curve.domain, n_u)
    lower = curve.evaluate(u, -1.0)
    upper = curve.evaluate(u[::-1], 1.0)
    start, end = end_caps(curve, n_arc)
    return np.concatenate([lower, end[::-1][1:-1], upper, start[::-1][1:-1]])


def _grid_triangles(nu: int, nv: int, offset: int = 0) -> np.ndarray:
    i, j = np.meshgrid(np.arange(nu - 1), np.arange(nv - 1), indexing="ij")
    a = offset + i * nv + j
    b, c, d = a + nv, a + nv + 1, a + 1
    tris = np.concatenate([np.stack([a, b, c], -1), np.stack([a, c, d], -1)], axis=-1)
    return tris.reshape(-1, 3)


def region_mesh(curve: DiskBSpline, nu: int = 81, nv: int = 21, caps: bool = True):
    """Triangulated region over an ``(nu, nv)`` grid of the parameter rectangle.

    Parameters
    ----------
    curve : DiskBSpline
    nu, nv : int
        Grid nodes along u and v (at least 2 each).
    caps : bool
        Add the two end caps as a strip between the end grid column and the disk arc.

    Returns
    -------
    meshio.Mesh
        Points of shape (n, 3) (z = 0), triangle cells, and point data ``u`` and ``v``
        (cap points carry the ``u`` of their end and the ``v`` of the grid point they
        continue).

    Raises
    ------
    ParameterError
        For counts that are not whole numbers >= 2, or more than :data:`MAX_SAMPLES` nodes.
    """
    import meshio

    if all(isinstance(n, numbers.Integral) for n in (nu, nv)) and min(nu, nv) < 2:
        raise ParameterError(f"region_mesh needs nu, nv >= 2, got ({nu}, {nv})")
    _check(curve, nu=(nu, 2), nv=(nv, 2))
    u = np.linspace(*curve.domain, nu)
    v = np.linspace(-1.0, 1.0, nv)
    uu, vv = np.meshgrid(u, v, indexing="ij")
    pts = [curve.evaluate(uu, vv).reshape(-1, 2)]
    pu, pv = [uu.ravel()], [vv.ravel()]
    tris = [_grid_triangles(nu, nv)]
    if caps:
        n = nu * nv
        for end, column in ((curve.domain[1], (nu - 1) * nv), (curve.domain[0], 0)):
            c, r, t, nrm, phi = _end_frame(curve, end)
            sign = 1.0 if end == curve.domain[1] else -1.0
            angles = v * phi if sign > 0 else np.pi - v * (np.pi - phi)
            pts.append(_arc(c, r, t, nrm, angles)[1:-1])
            pu.append(np.full(nv - 2, end))
            pv.append(v[1:-1])
            col = column + np.arange(nv)
            arc = np.concatenate([[col[0]], n + np.arange(nv - 2), [col[-1]]])
            quads = np.stack([col[:-1], col[1:], arc[1:], arc[:-1]], axis=-1)
            # In the (T, N) frame the column runs along +N; the end arc lies ahead of it (+T),
            # which makes these quads clockwise, the start arc behind it (counter-clockwise).
            # Reverse the end's so that every triangle is counter-clockwise like the grid's.
            if sign > 0:
                quads = quads[:, ::-1]
            tri = np.concatenate([quads[:, [0, 1, 2]], quads[:, [0, 2, 3]]])
            area_ok = (tri[:, 0] != tri[:, 2]) & (tri[:, 1] != tri[:, 2]) & (tri[:, 0] != tri[:, 1])
            tris.append(tri[area_ok])
            n += nv - 2
    points = np.concatenate(pts)
    points = np.column_stack([points, np.zeros(len(points))])
    return meshio.Mesh(
        points,
        [("triangle", np.concatenate(tris).astype(np.int64))],
        point_data={"u": np.concatenate(pu), "v": np.concatenate(pv)},
    )
