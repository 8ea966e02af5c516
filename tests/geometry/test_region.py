"""The region as geometry: outline with end caps, triangulated mesh, VTU round trip."""

from __future__ import annotations

import meshio
import numpy as np
import pytest

from ddbsc import DiskBSpline, outline, region_mesh
from ddbsc.geometry.region import end_caps


def tapering():
    """A degree-2 stroke whose radius changes at both ends, so the caps are not half disks."""
    disks = [[0.0, 0.0, 0.1], [1.0, 0.8, 0.5], [2.5, 0.6, 0.4], [3.5, -0.4, 0.15]]
    return DiskBSpline(disks, degree=2)


def curves():
    x = np.linspace(0.0, 5.0, 6)
    wave = DiskBSpline(np.column_stack([x, 0.6 * np.sin(x), [0.3, 0.4, 0.5, 0.45, 0.35, 0.25]]))
    # Right to left, on [-1, 2] with non-uniform knots: the normal (left of the tangent)
    # points down here, and the outline must still be counter-clockwise.
    knots = [-1, -1, -1, -1, 0.2, 2, 2, 2, 2]
    back = DiskBSpline(
        [[4, 1, 0.2], [3, 0, 0.3], [2, 1, 0.3], [1, 0.5, 0.4], [0, 0, 0.3]], 3, knots
    )
    return {"wave": wave, "tapering": tapering(), "reversed": back}


CURVES = curves()


def shoelace(poly):
    x, y = poly[:, 0], poly[:, 1]
    return 0.5 * np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y)


def triangle_areas(mesh):
    p = mesh.points[:, :2]
    t = mesh.cells_dict["triangle"]
    a, b = p[t[:, 1]] - p[t[:, 0]], p[t[:, 2]] - p[t[:, 0]]
    return 0.5 * (a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0])


def union_of_disks_area(curve, h=0.01):
    """Area of the union of the disk family on a pixel grid: an independent reference."""
    u = np.linspace(*curve.domain, 600)
    c, r = curve.skeleton(u), curve.radius(u)
    lo, hi = (c - r[:, None]).min(0), (c + r[:, None]).max(0)
    x = np.arange(lo[0], hi[0] + h, h)
    y = np.arange(lo[1], hi[1] + h, h)
    px, py = np.meshgrid(x, y, indexing="ij")
    inside = np.zeros(px.shape, dtype=bool)
    for ck, rk in zip(c, r, strict=True):
        inside |= (px - ck[0]) ** 2 + (py - ck[1]) ** 2 <= rk**2
    return inside.sum() * h * h


@pytest.mark.parametrize("name", CURVES)
def test_caps_join_the_sides_and_lie_on_the_end_circles(name):
    curve = CURVES[name]
    u0, u1 = curve.domain
    start, end = end_caps(curve, n_arc=33)
    np.testing.assert_allclose(start[0], curve.evaluate(u0, -1.0), atol=1e-12)
    np.testing.assert_allclose(start[-1], curve.evaluate(u0, 1.0), atol=1e-12)
    np.testing.assert_allclose(end[0], curve.evaluate(u1, 1.0), atol=1e-12)
    np.testing.assert_allclose(end[-1], curve.evaluate(u1, -1.0), atol=1e-12)
    for cap, u in ((start, u0), (end, u1)):
        dist = np.linalg.norm(cap - curve.skeleton(u), axis=-1)
        np.testing.assert_allclose(dist, curve.radius(u), atol=1e-12)
        # The cap goes round the far side: its middle point is r T ahead of the end (or
        # behind the start), where T is the unit tangent.
        tangent = curve.skeleton(u, 1) / np.linalg.norm(curve.skeleton(u, 1))
        ahead = 1.0 if u == u1 else -1.0
        np.testing.assert_allclose(
            cap[16], curve.skeleton(u) + ahead * curve.radius(u) * tangent, atol=1e-12
        )


@pytest.mark.parametrize("name", CURVES)
def test_outline_is_a_closed_counter_clockwise_boundary_of_the_union_of_disks(name):
    curve = CURVES[name]
    n_u, n_arc = 400, 64
    poly = outline(curve, n_u=n_u, n_arc=n_arc)
    assert poly.shape == (2 * n_u + 2 * n_arc - 4, 2)
    assert np.all(np.isfinite(poly))
    steps = np.linalg.norm(np.roll(poly, -1, axis=0) - poly, axis=-1)  # includes the wrap
    size = np.ptp(poly, axis=0).max()
    assert steps.max() < 0.02 * size
    assert steps.min() > 0  # no point repeated at the joins
    # Closed, simple and counter-clockwise: the shoelace area is positive and equals the
    # area of the union of all disks, computed independently on a pixel grid.
    area = shoelace(poly)
    assert area > 0
    assert area == pytest.approx(union_of_disks_area(curve), rel=0.01)


@pytest.mark.parametrize("name", CURVES)
def test_outline_joins_are_as_close_as_the_neighbouring_steps(name):
    curve = CURVES[name]
    n_u, n_arc = 200, 32
    poly = outline(curve, n_u=n_u, n_arc=n_arc)
    steps = np.linalg.norm(np.roll(poly, -1, axis=0) - poly, axis=-1)
    side = n_u - 1
    joins = [side, side + n_arc - 2, 2 * side + n_arc - 1, len(poly) - 1]
    cap_step = 2 * np.pi * max(curve.radius(curve.domain[0]), curve.radius(curve.domain[1]))
    for j in joins:
        assert steps[j] <= max(steps[j - 1], steps[(j + 1) % len(poly)], cap_step / n_arc) * 1.5


@pytest.mark.parametrize("name", CURVES)
def test_region_mesh_triangles_are_positive_and_cover_the_outline(name):
    curve = CURVES[name]
    nu, nv = 61, 17
    mesh = region_mesh(curve, nu=nu, nv=nv)
    tris = mesh.cells_dict["triangle"]
    areas = triangle_areas(mesh)
    assert np.all(areas > 0), f"{np.sum(areas <= 0)} of {areas.size} triangles not CCW"
    # The caps use the outline's angles when n_arc = nv, so the mesh fills that polygon.
    poly = outline(curve, n_u=nu, n_arc=nv)
    assert areas.sum() == pytest.approx(shoelace(poly), rel=1e-12)
    # Its boundary edges (in one triangle only) are exactly the outline's edges.
    edges = np.sort(np.concatenate([tris[:, [0, 1]], tris[:, [1, 2]], tris[:, [2, 0]]]), axis=1)
    unique, count = np.unique(edges, axis=0, return_counts=True)
    assert np.all(count <= 2)
    boundary = unique[count == 1]
    assert len(boundary) == len(poly)
    pts = mesh.points[:, :2]
    mids = np.sort(0.5 * (pts[boundary[:, 0]] + pts[boundary[:, 1]]), axis=0)
    ring = np.sort(0.5 * (poly + np.roll(poly, -1, axis=0)), axis=0)
    np.testing.assert_allclose(mids, ring, atol=1e-12)


@pytest.mark.parametrize("name", CURVES)
def test_region_mesh_point_data(name):
    curve = CURVES[name]
    nu, nv = 21, 7
    mesh = region_mesh(curve, nu=nu, nv=nv)
    u, v = mesh.point_data["u"], mesh.point_data["v"]
    n_grid = nu * nv
    assert mesh.points.shape == (n_grid + 2 * (nv - 2), 3)
    assert u.shape == v.shape == (len(mesh.points),)
    assert np.all(mesh.points[:, 2] == 0)
    # Grid points are s(u, v) at their own point data.
    np.testing.assert_allclose(mesh.points[:n_grid, :2], curve.evaluate(u[:n_grid], v[:n_grid]))
    assert set(np.unique(u[:n_grid]).round(12)) == set(np.linspace(*curve.domain, nu).round(12))
    assert np.all((v >= -1) & (v <= 1))
    # Cap points carry the u of their end and lie on that end's circle.
    caps = slice(n_grid, None)
    assert set(u[caps]) <= set(curve.domain)
    dist = np.linalg.norm(mesh.points[caps, :2] - curve.skeleton(u[caps]), axis=-1)
    np.testing.assert_allclose(dist, curve.radius(u[caps]), atol=1e-12)


def test_region_mesh_without_caps(cubic_curve):
    mesh = region_mesh(cubic_curve, nu=11, nv=5, caps=False)
    assert mesh.points.shape == (55, 3)
    assert len(mesh.cells_dict["triangle"]) == 2 * 10 * 4
    assert np.all(triangle_areas(mesh) > 0)


def test_region_mesh_rejects_tiny_grids(cubic_curve):
    with pytest.raises(ValueError, match=r"nu, nv >= 2, got \(1, 5\)"):
        region_mesh(cubic_curve, nu=1, nv=5)


def test_vtu_round_trip(tmp_path, cubic_curve):
    mesh = region_mesh(cubic_curve, nu=31, nv=9)
    path = tmp_path / "region.vtu"
    meshio.write(path, mesh)
    back = meshio.read(path)
    np.testing.assert_allclose(back.points, mesh.points, rtol=0, atol=1e-15)
    np.testing.assert_array_equal(back.cells_dict["triangle"], mesh.cells_dict["triangle"])
    for key in ("u", "v"):
        np.testing.assert_allclose(back.point_data[key], mesh.point_data[key], rtol=0, atol=0)
