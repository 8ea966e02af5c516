"""Strokes from SVG files (``ddbsc import-svg``) and the least-squares fit behind them.

The drawn outline is computed independently of ddbsc's reader: svgelements with its
transforms applied to the elements (``reify``), sampled densely, stroked with shapely
(round caps), or for a ``data-widths`` stroke the union of the hulls of consecutive disks.
The distance to the region's outline is the Hausdorff distance between the two boundaries,
each sampled every ``RESOLUTION``.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import shapely
import svgelements as se
from scipy.spatial import cKDTree
from shapely.geometry import LineString, Point, Polygon
from shapely.ops import unary_union

from ddbsc import CurveError, DiskBSpline, ParameterError, cli, outline
from ddbsc.geometry.fit import fit, greville_disks, lipschitz_radii
from ddbsc.scenes import load_scene, run_scene
from ddbsc.scenes.svg import SVGError, import_svg

SVG = Path(__file__).parents[1] / "data" / "svg"
FILES = ["lines", "arc", "bezier", "variable", "transforms"]
RESOLUTION = 0.05


def drawn_outlines(path) -> dict:
    """Stroke name -> the drawn region (shapely), in scene coordinates (y up)."""
    doc = se.SVG.parse(str(path), reify=True)
    height = float(doc.height)
    out = {}
    for e in doc.elements():
        if not (isinstance(e, se.Shape) and e.stroke is not None and e.stroke.value is not None):
            continue
        width = float(e.stroke_width)
        widths = e.values.get("data-widths")
        for j, sub in enumerate(se.Path(e).as_subpaths()):
            sub = se.Path(sub)
            n = max(200, int(sub.length() / (0.05 if widths is None else 0.8)))
            pts = np.asarray(sub.npoint(np.linspace(0, 1, n)), dtype=float)
            pts[:, 1] = height - pts[:, 1]
            if widths is None:
                region = LineString(pts).buffer(width / 2, quad_segs=64)
            else:
                scale = width / float(e.values["stroke-width"])
                w = np.array([float(x) for x in widths.split()]) * scale
                s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(pts, axis=0).T))])
                r = 0.5 * np.interp(s, np.linspace(0, s[-1], w.size), w)
                disks = [Point(*q).buffer(ri, quad_segs=32) for q, ri in zip(pts, r, strict=True)]
                region = unary_union(
                    [unary_union(pair).convex_hull for pair in zip(disks, disks[1:], strict=False)]
                )
            out[(e.id or "?") + ("" if j == 0 else f"-{j + 1}")] = region
    return out


def curve_region(curve: DiskBSpline):
    return unary_union([shapely.make_valid(Polygon(outline(curve, n_u=4000, n_arc=256)))])


def hausdorff(a, b, resolution: float = RESOLUTION) -> float:
    pa = shapely.get_coordinates(shapely.segmentize(a.boundary, resolution))
    pb = shapely.get_coordinates(shapely.segmentize(b.boundary, resolution))
    return float(max(cKDTree(pb).query(pa)[0].max(), cKDTree(pa).query(pb)[0].max()))


@pytest.mark.parametrize("name", FILES)
def test_imported_outlines_are_within_the_tolerance(name):
    path = SVG / f"{name}.svg"
    imported = import_svg(path)
    drawn = drawn_outlines(path)
    assert sorted(s.name for s in imported.strokes) == sorted(drawn)
    for stroke, result in zip(imported.strokes, imported.fits, strict=True):
        assert result.error <= imported.tol
        distance = hausdorff(drawn[stroke.name], curve_region(result.curve))
        # within the tolerance, up to the sampling of the two boundaries
        assert distance <= imported.tol + RESOLUTION, (stroke.name, distance, imported.tol)


def test_a_tighter_tolerance_is_met_too():
    imported = import_svg(SVG / "bezier.svg", tol=0.02)
    drawn = drawn_outlines(SVG / "bezier.svg")
    for stroke, result in zip(imported.strokes, imported.fits, strict=True):
        assert result.error <= 0.02
        assert hausdorff(drawn[stroke.name], curve_region(result.curve), 0.01) <= 0.02 + 0.01
    assert imported.fits[0].curve.n_disks > import_svg(SVG / "bezier.svg").fits[0].curve.n_disks


def test_the_arc_against_its_analytic_outline():
    """A half annulus of radii 94 and 106 about (150, 50) with round ends, known exactly."""
    (result,) = import_svg(SVG / "arc.svg").fits
    centre = Point(150, 50)
    ring = centre.buffer(106, quad_segs=2048).difference(centre.buffer(94, quad_segs=2048))
    half = ring.intersection(Polygon([(0, 50), (300, 50), (300, 200), (0, 200)]))
    drawn = unary_union([half, Point(50, 50).buffer(6, quad_segs=256),
                         Point(250, 50).buffer(6, quad_segs=256)])  # fmt: skip
    assert hausdorff(drawn, curve_region(result.curve), 0.02) <= 0.12 + 0.02
    assert result.curve.radius(np.linspace(0, 1, 50)) == pytest.approx(6.0, abs=0.12)


def test_transforms_widths_and_subpaths_are_read():
    imported = import_svg(SVG / "transforms.svg")
    strokes = {s.name: s for s in imported.strokes}
    assert list(strokes) == ["rotated", "scaled", "two-parts", "two-parts-2"]  # not the rect
    assert strokes["rotated"].radii[0] == 6.0  # stroke-width 12
    assert strokes["scaled"].radii[0] == pytest.approx(4.5)  # style 6, scaled by 1.5
    end = strokes["rotated"].points[-1]
    c, s = np.cos(np.radians(30)), np.sin(np.radians(30))
    assert end == pytest.approx([300 + 200 * c, 400 - (200 + 200 * s)])  # y flipped
    brush = import_svg(SVG / "variable.svg").strokes[0]
    assert brush.radii[0] == pytest.approx(2.0) and brush.radii[-1] == pytest.approx(3.0)
    assert brush.radii.max() == pytest.approx(15.0, abs=0.01)


def test_import_svg_writes_a_scene_that_runs(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert cli.main(["import-svg", str(SVG / "transforms.svg")]) == 0
    out = capsys.readouterr().out
    assert "rotated: " in out and "fit error" in out and "wrote transforms.toml: 4 curves" in out
    scene = load_scene(tmp_path / "transforms.toml", {"simulation.steps": 3})
    assert [b.name for b in scene.runs[0].bodies] == ["rotated", "scaled", "two-parts",
                                                       "two-parts-2"]  # fmt: skip
    imported = import_svg(SVG / "transforms.svg")
    for body, result in zip(scene.runs[0].bodies, imported.fits, strict=True):
        assert body.curve.disks == pytest.approx(result.curve.disks, rel=1e-9, abs=1e-9)
    summary = run_scene(scene, tmp_path / "out")[0]
    assert summary["status"] == "completed"
    assert cli.main(["import-svg", str(SVG / "transforms.svg")]) == 2
    assert "exists; give --force" in capsys.readouterr().err


def test_butt_caps_are_reported(tmp_path, capsys):
    svg = tmp_path / "butt.svg"
    svg.write_text(
        '<svg xmlns="http://www.w3.org/2000/svg" width="100" height="50">'
        '<path id="p" d="M 10 25 L 90 25" stroke="black" stroke-width="6"/></svg>'
    )
    code = cli.main(["import-svg", str(svg), "-o", str(tmp_path / "b.toml")])
    err = capsys.readouterr().err
    assert code == 0 and "ddbsc: warning: p: stroke-linecap butt: the region has round ends" in err


BAD = {
    "garbage.svg": ("this is not < xml", "not a readable SVG file"),
    "empty.svg": ("", "not a readable SVG file"),
    "html.svg": ("<html><body/></html>", "not an SVG file (no <svg> element)"),
    "filled.svg": (
        '<svg xmlns="http://www.w3.org/2000/svg"><rect width="5" height="5" fill="red"/></svg>',
        "nothing to bring in (1 shapes, none with a stroke",
    ),
    "zero.svg": (
        '<svg xmlns="http://www.w3.org/2000/svg"><path id="z" d="M0 0 L 10 0" stroke="black" '
        'stroke-width="0"/></svg>',
        "path 'z': stroke-width must be > 0",
    ),
    "widths.svg": (
        '<svg xmlns="http://www.w3.org/2000/svg"><path id="w" d="M0 0 L 10 0" stroke="black" '
        'data-widths="1 x 2"/></svg>',
        "path 'w': data-widths must be numbers",
    ),
    "point.svg": (
        '<svg xmlns="http://www.w3.org/2000/svg"><path d="M5 5 L 5 5" stroke="black"/></svg>',
        "the stroked shapes have no extent",
    ),
    "bulge.svg": (
        '<svg xmlns="http://www.w3.org/2000/svg"><path id="b" d="M0 50 L 100 50" stroke="black" '
        'stroke-width="2" data-widths="2 2 90 2 2"/></svg>',
        "b: no disk B-spline of degree 3 fits",
    ),
}


@pytest.mark.parametrize("name", BAD)
def test_bad_svg_files_exit_2_with_one_line(tmp_path, capsys, name):
    text, message = BAD[name]
    path = tmp_path / name
    path.write_text(text)
    code = cli.main(["import-svg", str(path), "-o", str(tmp_path / "out.toml")])
    err = capsys.readouterr().err
    assert code == 2, err
    assert err.startswith("ddbsc: error: ") and message in err, err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert not (tmp_path / "out.toml").exists()


def test_missing_file_and_bad_options(tmp_path, capsys):
    for argv, message in (
        ([str(tmp_path / "none.svg")], "none.svg: no such file"),
        ([str(SVG / "arc.svg"), "--tol", "0"], "--tol must be > 0"),
        ([str(SVG / "arc.svg"), "--degree", "9"], "--degree must be 1 to 5"),
    ):
        assert cli.main(["import-svg", *argv, "-o", str(tmp_path / "o.toml")]) == 2
        assert message in capsys.readouterr().err
    with pytest.raises(SVGError):
        import_svg(tmp_path / "none.svg")


# -- the fit ----------------------------------------------------------------------------------
def test_fit_of_a_straight_stroke_is_exact_with_four_disks():
    pts = np.column_stack([np.linspace(0, 100, 40), np.full(40, 5.0)])
    curve = DiskBSpline.fit(pts, 3.0, degree=3, tol=1e-6)
    assert curve.n_disks == 4
    assert curve.skeleton(np.linspace(0, 1, 11)) == pytest.approx(
        np.column_stack([np.linspace(0, 100, 11), np.full(11, 5.0)]), abs=1e-9
    )


def test_fit_meets_its_tolerance_and_keeps_the_envelope():
    t = np.linspace(0, 1.5 * np.pi, 500)
    pts = np.column_stack([80 * np.cos(t), 50 * np.sin(t)])
    radii = 4 + 3 * np.sin(3 * t) ** 2
    for tol in (0.5, 0.05, 0.005):
        result = fit(DiskBSpline, pts, radii, 3, tol)
        u = result.parameters
        dc = np.hypot(*(result.curve.skeleton(u) - pts).T)
        assert np.max(dc + np.abs(result.curve.radius(u) - radii)) <= tol
        uu = np.linspace(0, 1, 4001)
        speed = np.hypot(*result.curve.skeleton(uu, 1).T)
        assert np.all(np.abs(result.curve.radius(uu, 1)) < speed)  # the envelope exists
        assert result.radius_change == 0.0


def test_a_width_that_changes_too_fast_is_smoothed_or_refused():
    s = np.linspace(0, 100, 400)
    pts = np.column_stack([s, np.zeros_like(s)])
    radii = np.where(np.abs(s - 50) < 5, 20.0, 4.0)  # a bulge: |dr/ds| far above 1
    with pytest.raises(CurveError, match="width changes faster than the stroke advances"):
        fit(DiskBSpline, pts, radii, 3, tol=4.0)
    result = fit(DiskBSpline, pts, radii, 3, tol=12.0)  # a looser tolerance: smoothed within it
    assert result.error <= 12.0
    uu = np.linspace(0, 1, 4001)
    speed = np.hypot(*result.curve.skeleton(uu, 1).T)
    assert np.all(np.abs(result.curve.radius(uu, 1)) < speed)


def test_lipschitz_radii_only_thin_where_the_width_changes_too_fast():
    s = np.linspace(0, 10, 101)
    radii = np.where(np.abs(s - 5) < 1, 6.0, 1.0)
    lowered = lipschitz_radii(radii, s, 0.5)
    assert np.all(lowered <= radii) and np.all(np.abs(np.diff(lowered)) <= 0.5 * 0.1 + 1e-12)
    assert lowered[0] == 1.0 and lowered[50] == pytest.approx(1.0 + 0.5 * 1.0)  # 1 from r = 1
    smooth = 3.0 + 0.1 * s
    assert np.array_equal(lipschitz_radii(smooth, s, 0.5), smooth)


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (([[0, 0], [1, 0]], [1, 1], 3), "needs at least 4 distinct points"),
        (([[0, 0, 0]], [1]), "points must have shape"),
        (([[0, 0], [1, 0], [2, 0], [3, 0]], [1, 1, 0, 1]), "radii must be > 0"),
        (([[0, 0], [1, 0], [2, 0], [3, np.nan]], 1.0), "finite"),
        (([[0, 0], [1, 0], [2, 0], [3, 0]], 1.0, 3, -1.0), "tol must be > 0"),
        (([[0, 0], [1, 0], [2, 0], [3, 0]], 1.0, 7), "degree must be an integer from 1 to 5"),
    ],
)
def test_fit_refuses_bad_samples(args, message):
    with pytest.raises(ParameterError, match=message):
        fit(DiskBSpline, *args)


def test_greville_disks_give_a_straight_stroke_constant_speed():
    hand = [[100, 500, 30], [900, 500, 30]]
    disks = greville_disks(hand, n_disks=8)
    curve = DiskBSpline(disks, degree=3)
    speed = np.hypot(*curve.skeleton(np.linspace(0, 1, 101), 1).T)
    assert speed == pytest.approx(800.0, rel=1e-12)
    even = DiskBSpline(np.column_stack([np.linspace(100, 900, 8), np.full(8, 500),
                                        np.full(8, 30)]))  # fmt: skip
    assert np.ptp(np.hypot(*even.skeleton(np.linspace(0, 1, 101), 1).T)) > 100  # not constant
    builtin = load_scene("experiment-1").runs[0].bodies[0].curve.disks
    assert disks[:, 0] == pytest.approx(builtin[:, 0], abs=0.05)  # what experiment-1 has


def test_summary_of_a_fit_scene_names_its_source(tmp_path):
    assert cli.main(["import-svg", str(SVG / "arc.svg"), "-o", str(tmp_path / "a.toml")]) == 0
    text = (tmp_path / "a.toml").read_text()
    assert "arc.svg" in text and "fit error" in text
    summary = run_scene(load_scene(tmp_path / "a.toml", {"simulation.steps": 2}), tmp_path / "o")
    assert json.loads((tmp_path / "o" / "summary.json").read_text())["status"] == "completed"
    assert summary[0]["curves"] == ["arc"]
