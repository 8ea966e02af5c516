"""The meshes of a frame, for many curves at once: region, outline, skeleton and disks.

:class:`FrameGeometry` samples the curves of a run on fixed parameters, so that the basis
functions are evaluated once per knot vector and a frame is a few array operations per
group of curves that share their knots, whatever their number.

- **region**: quads over the ``(nu, nv)`` grid of the parameter rectangle, and each end cap
  (the arc of the end disk that eq. (4) leaves out, ``docs/math.md``) as rings of quads
  between the end column and the arc, with a triangle at each corner. Point data: ``u``,
  ``v``, ``curve``, ``radius``, ``velocity`` and ``displacement`` (3 components, z = 0),
  ``stretch`` and the energy densities of :mod:`ddbsc.output.fields`
  (``kinetic_energy_density``, ``tension_energy_density``, ``rigidity_energy_density``,
  ``potential_energy_density``, ``total_energy_density``); cell data ``curve`` and ``cap``
  (0 on the region of eq. (4), 1 on the start cap, 2 on the end cap). Cap points carry the
  ``(u, v)``, velocity, stretch and densities of the end-column point at the same ``v``
  (the dynamics ignore the caps); their displacement is their own.
- **outline**: the closed boundary with both caps (as :func:`ddbsc.geometry.region.outline`),
  line cells; point data ``curve``.
- **skeleton**: ``c(u)``, line cells; point data ``curve``, ``u``, ``radius``, ``velocity``.
- **disks**: one vertex per control disk at its centre; point data ``curve``, ``disk``,
  ``radius``, ``diameter``, ``velocity`` (of the centre), ``radius_rate`` and
  ``displacement``, so that a glyph scaled by ``diameter`` (or by ``radius`` with factor 2,
  since VTK's glyph sources have radius 0.5) draws the control circles.

``displacement`` and ``stretch`` (``|s_u| / |s_u|`` of the reference) are measured from a
reference frame: the first frame of the run.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..geometry.curve import DiskBSpline, region_point
from .fields import ENERGIES, Sampler, coefficient_array, coefficients, tensor_fields
from .layout import SERIES  # noqa: F401 - the meshes of a frame, named where the files are
from .vtk import LINE, QUAD, TRIANGLE, VERTEX, Piece

#: Default resolution: region grid (nu, nv), outline samples per side and points per end
#: cap, skeleton samples.
REGION_GRID = (81, 21)
OUTLINE_SAMPLES, CAP_ARC = 200, 32
SKELETON_SAMPLES = 200


def sampling(grid) -> dict[str, int]:
    """Outline and skeleton sampling in proportion to a region grid ``(nu, nv)``: the
    defaults at :data:`REGION_GRID`, fewer for a coarser grid (a scene of 10,000 grass
    blades on a 9 x 3 grid wrote 464 outline and 200 skeleton points a blade, most of its
    400 MB a frame), never fewer points along than the grid has nodes.

    Returns
    -------
    dict
        ``outline_samples``, ``cap_arc``, ``skeleton_samples`` for :class:`FrameGeometry`.
    """
    nu, nv = (int(g) for g in grid)
    along = max(nu, math.ceil(OUTLINE_SAMPLES * nu / REGION_GRID[0]))
    return {
        "outline_samples": min(OUTLINE_SAMPLES, along),
        "cap_arc": min(CAP_ARC, max(4, math.ceil(CAP_ARC * nv / REGION_GRID[1]))),
        "skeleton_samples": min(SKELETON_SAMPLES, along),
    }


_SIDES = np.array([-1.0, 1.0])


def cap_rings(nv: int) -> int:
    """Rings of quads in each end cap of a region grid with ``nv`` nodes across."""
    return max(2, (nv - 1) // 4)


def _zero3(xy: np.ndarray) -> np.ndarray:
    """(..., 2) -> (..., 3) with z = 0."""
    out = np.zeros(xy.shape[:-1] + (3,))
    out[..., :2] = xy
    return out


def end_frames(du: np.ndarray, end: int):
    """Centre, radius, tangent, normal and envelope angle at the first (0) or last (-1) u-point.

    ``du`` is (S, nu, >=2, 3); returns arrays over the S curves: c (S, 2), r (S,),
    t (S, 2), n (S, 2), phi (S,) (as :func:`ddbsc.geometry.region.end_caps`).
    """
    row = du[:, end]
    c, dc, r, dr = row[:, 0, :2], row[:, 1, :2], row[:, 0, 2], row[:, 1, 2]
    a = np.hypot(dc[:, 0], dc[:, 1])
    t = dc / a[:, None]
    n = np.stack([-t[:, 1], t[:, 0]], axis=-1)
    phi = np.arctan2(np.sqrt(1.0 - (dr / a) ** 2), -dr / a)
    return c, r, t, n, phi


def _arc(c, r, t, n, angles):
    """Points ``c + r (cos a t + sin a n)``: (S, 2), (S,), ..., angles (S, m) -> (S, m, 2)."""
    cos, sin = np.cos(angles)[..., None], np.sin(angles)[..., None]
    return c[:, None] + r[:, None, None] * (cos * t[:, None] + sin * n[:, None])


@dataclass
class _Topology:
    """Connectivity of one curve's region: grid quads, cap quads, cap triangles."""

    n_points: int
    quads: np.ndarray
    triangles: np.ndarray
    quad_cap: np.ndarray
    triangle_cap: np.ndarray
    source: np.ndarray  # (n_points,) index of the grid point whose fields a point carries


def region_topology(nu: int, nv: int, rings: int) -> _Topology:
    """Cells of one curve's region mesh (see the module docstring); points are the grid
    ``i * nv + j`` first, then the end cap's rings, then the start cap's."""
    idx = np.arange(nu * nv).reshape(nu, nv)
    quads = [np.stack([idx[:-1, :-1], idx[1:, :-1], idx[1:, 1:], idx[:-1, 1:]], -1).reshape(-1, 4)]
    quad_cap = [np.zeros(len(quads[0]), dtype=np.int8)]
    triangles, triangle_cap = [], []
    source = [np.arange(nu * nv)]
    n = nu * nv
    if nv >= 3 and rings >= 1:
        for column, cap in ((nu - 1, 2), (0, 1)):
            ring = np.empty((rings + 1, nv), dtype=np.int64)
            ring[0] = idx[column]
            ring[1:, 0], ring[1:, -1] = idx[column, 0], idx[column, -1]
            ring[1:, 1:-1] = n + np.arange(rings * (nv - 2)).reshape(rings, nv - 2)
            source.append(np.tile(idx[column, 1:-1], rings))
            n += rings * (nv - 2)
            a, b = ring[:-1], ring[1:]
            q = np.stack([a[:, 1:-2], b[:, 1:-2], b[:, 2:-1], a[:, 2:-1]], -1).reshape(-1, 4)
            low = np.stack([a[:, 0], b[:, 1], a[:, 1]], -1)
            high = np.stack([a[:, -2], b[:, -2], a[:, -1]], -1)
            t = np.concatenate([low, high])
            if cap == 1:  # the start cap's rings go backwards along u: reverse the order
                q, t = q[:, ::-1], t[:, ::-1]
            quads.append(q)
            triangles.append(t)
            quad_cap.append(np.full(len(q), cap, dtype=np.int8))
            triangle_cap.append(np.full(len(t), cap, dtype=np.int8))
    return _Topology(
        n,
        np.concatenate(quads),
        np.concatenate(triangles) if triangles else np.zeros((0, 3), dtype=np.int64),
        np.concatenate(quad_cap),
        np.concatenate(triangle_cap) if triangle_cap else np.zeros(0, dtype=np.int8),
        np.concatenate(source),
    )


class _Group:
    """Curves of a frame that share degree and knots, with their samplers."""

    def __init__(self, members, degree, knots, grid, n_outline, n_skeleton):
        self.members = np.asarray(members)
        nu, nv = grid
        lo, hi = knots[degree], knots[-degree - 1]
        self.region = Sampler(degree, knots, np.linspace(lo, hi, nu))
        self.outline = Sampler(degree, knots, np.linspace(lo, hi, n_outline))
        self.skeleton = (
            self.outline
            if n_skeleton == n_outline
            else Sampler(degree, knots, np.linspace(lo, hi, n_skeleton))
        )


class FrameGeometry:
    """Frames of fixed curves (their number, degrees and knots): the meshes of :data:`SERIES`.

    Parameters
    ----------
    curves : sequence of DiskBSpline
        The curves of the run in output order; their shapes are the default reference of
        ``displacement`` and ``stretch``.
    materials : sequence of Material or None, optional
        One per curve, for the energy densities (zero without).
    grid : (int, int)
        Region grid ``(nu, nv)``, at least (2, 2); caps need ``nv >= 3``.
    outline_samples, cap_arc, skeleton_samples : int
        Outline samples per side and per end cap, skeleton samples.
    """

    def __init__(
        self,
        curves: Sequence[DiskBSpline],
        materials=None,
        grid=REGION_GRID,
        outline_samples: int = OUTLINE_SAMPLES,
        cap_arc: int = CAP_ARC,
        skeleton_samples: int = SKELETON_SAMPLES,
    ):
        nu, nv = (int(g) for g in grid)
        if nu < 2 or nv < 2:
            raise ValueError(f"the region grid needs nu, nv >= 2, got ({nu}, {nv})")
        self.grid = (nu, nv)
        self.n_curves = len(curves)
        self.n_disks = [c.n_disks for c in curves]
        self.n_outline, self.cap_arc, self.n_skeleton = outline_samples, cap_arc, skeleton_samples
        self.v = np.linspace(-1.0, 1.0, nv)
        self.rings = cap_rings(nv)
        self.topology = region_topology(nu, nv, self.rings)
        keys: dict[tuple, list[int]] = {}
        for i, c in enumerate(curves):
            keys.setdefault((c.degree, c.knots.tobytes()), []).append(i)
        self.groups = [
            _Group(
                m,
                curves[m[0]].degree,
                curves[m[0]].knots,
                self.grid,
                outline_samples,
                skeleton_samples,
            )
            for m in keys.values()
        ]
        materials = [None] * len(curves) if materials is None else list(materials)
        self.coefficients = []
        for g in self.groups:
            uu, vv = np.meshgrid(g.region.u, self.v, indexing="ij")
            per = [coefficients(materials[i], uu, vv) for i in g.members]
            stacked = {k: np.stack([np.broadcast_to(p[k], uu.shape) for p in per]) for k in per[0]}
            self.coefficients.append(coefficient_array(stacked, len(per), *uu.shape))
        self._static = self._static_data()
        self.reference = None
        self.set_reference([c.disks for c in curves])

    # -- fixed parts --------------------------------------------------------------------
    def _static_data(self) -> dict:
        nu, nv = self.grid
        topo, S = self.topology, self.n_curves
        m = topo.n_points
        shift = (np.arange(S) * m)[:, None, None]
        u_all = np.empty((S, m))
        for g in self.groups:
            uu = np.repeat(g.region.u, nv)
            u_all[g.members] = uu[topo.source]
        v_all = np.tile(self.v, nu)[topo.source]
        out = {
            "region_cells": [
                (QUAD, (topo.quads[None] + shift).reshape(-1, 4)),
                (TRIANGLE, (topo.triangles[None] + shift).reshape(-1, 3)),
            ],
            "region_cell_data": {
                "curve": np.concatenate(
                    [
                        np.repeat(np.arange(S, dtype=np.int32), len(topo.quads)),
                        np.repeat(np.arange(S, dtype=np.int32), len(topo.triangles)),
                    ]
                ),
                "cap": np.concatenate([np.tile(topo.quad_cap, S), np.tile(topo.triangle_cap, S)]),
            },
            "region_u": u_all.ravel(),
            "region_v": np.tile(v_all, S),
            "region_curve": np.repeat(np.arange(S, dtype=np.int32), m),
        }
        n_out = 2 * self.n_outline + 2 * self.cap_arc - 4
        ring = np.arange(n_out)
        out["outline_cells"] = [
            (
                LINE,
                (
                    np.stack([ring, np.roll(ring, -1)], -1)[None]
                    + (np.arange(S) * n_out)[:, None, None]
                ).reshape(-1, 2),
            )
        ]
        out["outline_curve"] = np.repeat(np.arange(S, dtype=np.int32), n_out)
        k = self.n_skeleton
        seg = np.stack([np.arange(k - 1), np.arange(1, k)], -1)
        out["skeleton_cells"] = [
            (LINE, (seg[None] + (np.arange(S) * k)[:, None, None]).reshape(-1, 2))
        ]
        out["skeleton_curve"] = np.repeat(np.arange(S, dtype=np.int32), k)
        us = np.empty((S, k))
        for g in self.groups:
            us[g.members] = g.skeleton.u
        out["skeleton_u"] = us.ravel()
        n_disks = sum(self.n_disks)
        out["disks_cells"] = [(VERTEX, np.arange(n_disks)[:, None])]
        out["disks_curve"] = np.repeat(np.arange(S, dtype=np.int32), self.n_disks)
        out["disks_index"] = np.concatenate([np.arange(n, dtype=np.int32) for n in self.n_disks])
        return out

    def set_reference(self, disks: Sequence[np.ndarray]) -> None:
        """Make the curves with these control disks (one (N, 3) array each) the reference
        of ``displacement`` and ``stretch``."""
        self.reference = None
        region = self._region(disks, [np.zeros_like(np.asarray(d, dtype=float)) for d in disks])
        self.reference = {
            "region": region["points"],
            "speed": region["speed"],
            "disks": np.concatenate([np.asarray(d, dtype=float)[:, :2] for d in disks]),
        }

    # -- per frame ----------------------------------------------------------------------
    def _stack(self, arrays, group) -> np.ndarray:
        return np.stack([np.asarray(arrays[i], dtype=float).reshape(-1, 3) for i in group.members])

    def _region(self, disks, pdot, with_energies: bool = False) -> dict:
        nu, nv = self.grid
        topo, S, m = self.topology, self.n_curves, self.topology.n_points
        points = np.empty((S, m, 2))
        velocity = np.empty((S, m, 2))
        speed = np.empty((S, m))
        radius = np.empty((S, m))
        energies = {k: np.empty((S, m)) for k in ENERGIES} if with_energies else None
        for g, coef in zip(self.groups, self.coefficients, strict=True):
            x, xdot = self._stack(disks, g), self._stack(pdot, g)
            du = g.region.derivatives(x)
            d, sdot, dens = tensor_fields(
                du, g.region.derivatives(xdot, 1), self.v, coef if with_energies else None
            )
            grid_pts = d[..., 0, :].reshape(len(x), nu * nv, 2)
            pts = [grid_pts]
            if len(topo.source) > nu * nv:
                frac = np.arange(1, self.rings + 1) / self.rings
                for end in (-1, 0):
                    c, r, t, n, phi = end_frames(du, end)
                    if end == -1:
                        angles = self.v[None, 1:-1] * phi[:, None]
                    else:
                        angles = np.pi - self.v[None, 1:-1] * (np.pi - phi[:, None])
                    arc = _arc(c, r, t, n, angles)  # (S, nv - 2, 2)
                    col = d[:, end, 1:-1, 0, :]
                    rings = col[:, None] + frac[None, :, None, None] * (arc - col)[:, None]
                    pts.append(rings.reshape(len(x), -1, 2))
            points[g.members] = np.concatenate(pts, axis=1)
            # every field on the grid as one (S, nu nv, F) array, spread to the cap points
            # (which carry their end column's values) by one gather
            columns = [sdot, np.hypot(d[..., 1, 0], d[..., 1, 1])[..., None]]
            columns.append(np.broadcast_to(du[:, :, None, 0, 2:3], d.shape[:3] + (1,)))
            if with_energies:
                columns += [dens[k][..., None] for k in ENERGIES]
            grid = np.concatenate(columns, axis=-1).reshape(len(x), nu * nv, -1)
            spread = grid[:, topo.source]
            velocity[g.members] = spread[..., :2]
            speed[g.members] = spread[..., 2]
            radius[g.members] = spread[..., 3]
            if with_energies:
                for n, k in enumerate(ENERGIES):
                    energies[k][g.members] = spread[..., 4 + n]
        return {
            "points": points,
            "velocity": velocity,
            "speed": speed,
            "radius": radius,
            "energies": energies,
        }

    def region(self, disks, pdot) -> Piece:
        """The region mesh of all curves (see the module docstring)."""
        r = self._region(disks, pdot, with_energies=True)
        s = self._static
        pd = {
            "u": s["region_u"],
            "v": s["region_v"],
            "curve": s["region_curve"],
            "radius": r["radius"].ravel(),
            "velocity": _zero3(r["velocity"].reshape(-1, 2)),
            "displacement": _zero3((r["points"] - self.reference["region"]).reshape(-1, 2)),
            "stretch": (r["speed"] / self.reference["speed"]).ravel(),
        }
        pd |= {f"{k}_energy_density": r["energies"][k].ravel() for k in ENERGIES}
        return Piece(
            _zero3(r["points"].reshape(-1, 2)), s["region_cells"], pd, s["region_cell_data"]
        )

    def outline(self, disks) -> Piece:
        """The closed outlines of all curves."""
        n_out = 2 * self.n_outline + 2 * self.cap_arc - 4
        pts = np.empty((self.n_curves, n_out, 2))
        for g in self.groups:
            du = g.outline.derivatives(self._stack(disks, g), 1)
            c, dc = du[:, :, None, 0, :2], du[:, :, None, 1, :2]
            sides = region_point(c, dc, du[:, :, None, 0, 2], du[:, :, None, 1, 2], _SIDES)
            lower, upper = sides[:, :, 0], sides[:, ::-1, 1]
            c1, r1, t1, n1, phi1 = end_frames(du, -1)
            end = _arc(c1, r1, t1, n1, phi1[:, None] * np.linspace(1.0, -1.0, self.cap_arc))
            c0, r0, t0, n0, phi0 = end_frames(du, 0)
            span = np.linspace(0.0, 1.0, self.cap_arc)[None] * (2 * np.pi - 2 * phi0[:, None])
            start = _arc(c0, r0, t0, n0, -phi0[:, None] - span)
            pts[g.members] = np.concatenate(
                [lower, end[:, ::-1][:, 1:-1], upper, start[:, ::-1][:, 1:-1]], axis=1
            )
        s = self._static
        return Piece(_zero3(pts.reshape(-1, 2)), s["outline_cells"], {"curve": s["outline_curve"]})

    def skeleton(self, disks, pdot) -> Piece:
        """The skeletons ``c(u)`` of all curves."""
        k = self.n_skeleton
        c = np.empty((self.n_curves, k, 3))
        cdot = np.empty((self.n_curves, k, 3))
        for g in self.groups:
            c[g.members] = g.skeleton.derivatives(self._stack(disks, g), 0)[:, :, 0]
            cdot[g.members] = g.skeleton.derivatives(self._stack(pdot, g), 0)[:, :, 0]
        s = self._static
        pd = {
            "curve": s["skeleton_curve"],
            "u": s["skeleton_u"],
            "radius": c[..., 2].ravel(),
            "velocity": _zero3(cdot[..., :2].reshape(-1, 2)),
        }
        return Piece(_zero3(c[..., :2].reshape(-1, 2)), s["skeleton_cells"], pd)

    def disks(self, disks, pdot) -> Piece:
        """The control disks of all curves as vertices."""
        d = np.concatenate([np.asarray(x, dtype=float).reshape(-1, 3) for x in disks])
        ddot = np.concatenate([np.asarray(x, dtype=float).reshape(-1, 3) for x in pdot])
        s = self._static
        pd = {
            "curve": s["disks_curve"],
            "disk": s["disks_index"],
            "radius": d[:, 2],
            "diameter": 2.0 * d[:, 2],
            "velocity": _zero3(ddot[:, :2]),
            "radius_rate": ddot[:, 2],
            "displacement": _zero3(d[:, :2] - self.reference["disks"]),
        }
        return Piece(_zero3(d[:, :2]), s["disks_cells"], pd)

    def frame(self, disks, pdot=None) -> dict[str, Piece]:
        """Every mesh of :data:`SERIES` for the curves with these disks and velocities.

        Parameters
        ----------
        disks : sequence of ndarray (N, 3)
            Control disks of each curve, in the order of the constructor's curves.
        pdot : sequence of ndarray (3N,) or (N, 3), optional
            Generalized velocities; zero if omitted.
        """
        if len(disks) != self.n_curves:
            raise ValueError(f"{len(disks)} curves given for a geometry of {self.n_curves}")
        if pdot is None:
            pdot = [np.zeros(np.shape(d)) for d in disks]
        return {
            "region": self.region(disks, pdot),
            "outline": self.outline(disks),
            "skeleton": self.skeleton(disks, pdot),
            "disks": self.disks(disks, pdot),
        }
