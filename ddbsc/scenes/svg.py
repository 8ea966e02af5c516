"""Strokes drawn in a vector tool, brought in as disk B-spline curves (``ddbsc import-svg``).

The SVG file is read by `svgelements <https://github.com/meerk40t/svgelements>`_, which
applies the transforms of the elements and their groups and turns every shape (``path``,
``line``, ``polyline``, ``polygon``, ``rect``, ``circle``, ``ellipse``) into lines, arcs and
Beziers. Every stroked shape gives one curve per subpath: its points, sampled densely along
it, are the skeleton and half the stroke width is the radius, fitted by
:func:`ddbsc.geometry.fit.fit` within a stated tolerance.

The width is ``stroke-width`` (from the attribute, the style or a parent group, scaled by the
transform), or, for a **variable-width stroke**, the attribute ``data-widths="w0 w1 ... wk"``
on the shape: widths at evenly spaced arc lengths from the shape's start to its end,
interpolated linearly between (scaled by the transform like ``stroke-width``). The region of
a disk B-spline curve has round ends; a stroke drawn with ``stroke-linecap`` butt or square
differs from it there by up to its radius, which is reported as a warning.

SVG's y axis points down; the scene's points up: ``y_scene = height - y_svg`` (the height of
the drawing's viewport).
"""

from __future__ import annotations

import logging
import math
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import DDBSCError

log = logging.getLogger(__name__)

#: Most samples along one stroke (bounded work for any file).
MAX_SAMPLES = 20000
#: Most strokes of one file.
MAX_STROKES = 1000
#: Most bytes of a file read.
MAX_BYTES = 50_000_000


class SVGError(DDBSCError, ValueError):
    """An SVG file that cannot be read or holds no stroke to bring in."""


@dataclass
class Stroke:
    """One stroked subpath of the drawing, sampled.

    Attributes
    ----------
    name : str
        The shape's ``id`` (``-2``, ``-3``... for later subpaths), else ``path-K``.
    points : ndarray, shape (m, 2)
        Samples along the skeleton, in scene coordinates (y up).
    radii : ndarray, shape (m,)
        Half the stroke width at each sample.
    cap : str
        ``stroke-linecap`` (``butt``, ``round`` or ``square``).
    closed : bool
        The subpath ends where it started.
    """

    name: str
    points: np.ndarray
    radii: np.ndarray
    cap: str = "butt"
    closed: bool = False


@dataclass
class Imported:
    """The strokes of a file and their fits.

    Attributes
    ----------
    source : Path
    strokes : list of Stroke
    fits : list of ddbsc.geometry.fit.Fit
    tol : float
        The tolerance of every fit.
    height : float
        The viewport height used to flip y.
    warnings : list of str
    """

    source: Path
    strokes: list
    fits: list
    tol: float
    height: float
    warnings: list = field(default_factory=list)


def _widths(element, scale: float, where: str) -> np.ndarray | None:
    text = element.values.get("data-widths")
    if text is None:
        return None
    try:
        widths = np.array([float(w) for w in re.split(r"[\s,]+", text.strip()) if w], dtype=float)
    except ValueError:
        raise SVGError(f"{where}: data-widths must be numbers, got {text[:40]!r}") from None
    if widths.size < 1 or not np.all(np.isfinite(widths)) or np.any(widths <= 0):
        raise SVGError(f"{where}: data-widths must be one or more numbers > 0, got {text[:40]!r}")
    return widths * scale


def _sample(subpath, step: float) -> np.ndarray:
    """Points along a subpath, about ``step`` apart (at least 8 per segment)."""
    import svgelements as se

    out = []
    segments = [s for s in subpath if not isinstance(s, se.Move) and s.start is not None]
    budget = MAX_SAMPLES // max(1, len(segments))
    for seg in segments:
        if seg.start == seg.end and not isinstance(seg, se.Arc | se.CubicBezier):
            continue
        length = float(seg.length(error=1e-9))
        if not math.isfinite(length) or length <= 0:
            continue
        n = int(min(budget, max(8, math.ceil(length / step)))) + 1
        pts = np.array([[p.x, p.y] for p in (seg.point(t) for t in np.linspace(0, 1, n))])
        out.append(pts if not out else pts[1:])
    return np.concatenate(out) if out else np.zeros((0, 2))


def read_strokes(path: str | Path, step: float | None = None) -> tuple[list[Stroke], float]:
    """The stroked subpaths of an SVG file, sampled, in scene coordinates.

    Parameters
    ----------
    path : path-like
    step : float, optional
        Spacing of the samples (default: 1/1000 of the drawing's size).

    Returns
    -------
    strokes : list of Stroke
    height : float
        The viewport height (``y_scene = height - y_svg``).

    Raises
    ------
    SVGError
        If the file cannot be read or parsed, or holds no stroked shape.
    """
    import svgelements as se

    path = Path(path)
    if not path.is_file():
        raise SVGError(f"{path}: no such file")
    if path.stat().st_size > MAX_BYTES:
        raise SVGError(f"{path}: larger than {MAX_BYTES // 1_000_000} MB")
    try:
        doc = se.SVG.parse(str(path), reify=False)
    except Exception as err:  # ElementTree's ParseError, svgelements' own, decoding errors
        text = str(err).splitlines()[0] if str(err) else type(err).__name__
        raise SVGError(f"{path}: not a readable SVG file ({text})") from None
    if not isinstance(doc, se.SVG):
        raise SVGError(f"{path}: not an SVG file (no <svg> element)")
    height = float(doc.height) if doc.height else 0.0
    shapes = []
    for element in doc.elements():
        if isinstance(element, se.Shape) and not isinstance(element, se.Text):
            shapes.append(element)
    stroked = [e for e in shapes if e.stroke is not None and e.stroke.value is not None]
    if not stroked:
        what = f"{len(shapes)} shapes, none with a stroke" if shapes else "no shapes"
        raise SVGError(f"{path}: nothing to bring in ({what}; give the paths a stroke)")
    paths = []
    for k, element in enumerate(stroked):
        try:
            p = abs(se.Path(element))  # abs(): with its transform applied to the segments
        except Exception as err:
            raise SVGError(
                f"{path}: shape {element.id or k}: cannot read its geometry ({err})"
            ) from None
        paths.append(p)
    boxes = [p.bbox() for p in paths if p.bbox() is not None]
    if not boxes:
        raise SVGError(f"{path}: the stroked shapes have no geometry")
    box = np.array(boxes, dtype=float)
    size = float(np.hypot(box[:, 2].max() - box[:, 0].min(), box[:, 3].max() - box[:, 1].min()))
    if not math.isfinite(size) or size <= 0:
        raise SVGError(f"{path}: the stroked shapes have no extent")
    if not height:
        height = float(box[:, 3].max() + box[:, 1].min())
    step = step or size / 1000.0
    strokes: list[Stroke] = []
    for k, (element, p) in enumerate(zip(stroked, paths, strict=True)):
        base = element.id or f"path-{k + 1}"
        where = f"{path}: {type(element).__name__.lower()} {base!r}"
        raw = float(element.stroke_width or 0.0)
        width = float(element.implicit_stroke_width or 0.0)
        scale = width / raw if raw > 0 else math.sqrt(abs(element.transform.determinant))
        widths = _widths(element, scale, where)
        if widths is None and not width > 0:
            raise SVGError(f"{where}: stroke-width must be > 0, got {raw:g}")
        cap = str(element.values.get("stroke-linecap", "butt")).strip() or "butt"
        subpaths = [_sample(sub, step) for sub in p.as_subpaths()]
        subpaths = [s for s in subpaths if len(s) >= 2]
        if not subpaths:
            log.warning("%s: no length, left out", where)
            continue
        lengths = [
            np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(s, axis=0).T))]) for s in subpaths
        ]
        total = sum(float(s[-1]) for s in lengths)
        offset = 0.0
        for j, (pts, s) in enumerate(zip(subpaths, lengths, strict=True)):
            if widths is None:
                radii = np.full(len(pts), 0.5 * width)
            else:
                at = np.linspace(0.0, total, widths.size) if widths.size > 1 else np.zeros(1)
                radii = 0.5 * np.interp(offset + s, at, widths)
            offset += float(s[-1])
            scene = np.column_stack([pts[:, 0], height - pts[:, 1]])
            closed = bool(np.hypot(*(pts[-1] - pts[0])) <= 1e-9 * size)
            strokes.append(Stroke(base if j == 0 else f"{base}-{j + 1}", scene, radii, cap, closed))
            if len(strokes) > MAX_STROKES:
                raise SVGError(f"{path}: more than {MAX_STROKES} strokes")
    if not strokes:
        raise SVGError(f"{path}: the stroked shapes have no length")
    return strokes, height


def import_svg(path: str | Path, tol: float | None = None, degree: int = 3) -> Imported:
    """Read the strokes of an SVG file and fit a disk B-spline curve to each.

    Parameters
    ----------
    path : path-like
    tol : float, optional
        Fit tolerance (see :func:`ddbsc.geometry.fit.fit`); default 2 % of the median stroke
        radius, and at least 1/2000 of the drawing's size.
    degree : int

    Raises
    ------
    SVGError
        For a file that cannot be read, or a stroke that no curve fits within ``tol``.
    """
    from ..errors import CurveError, ParameterError
    from ..geometry.curve import DiskBSpline
    from ..geometry.fit import fit

    strokes, height = read_strokes(path)
    if tol is None:
        pts = np.concatenate([s.points for s in strokes])
        size = float(np.hypot(*np.ptp(pts, axis=0)))
        radius = float(np.median(np.concatenate([s.radii for s in strokes])))
        tol = max(0.02 * radius, size / 2000.0)
    fits, notes = [], []
    for stroke in strokes:
        if stroke.cap != "round":
            notes.append(
                f"{stroke.name}: stroke-linecap {stroke.cap}: the region has round ends, "
                f"{stroke.radii[0]:.3g} and {stroke.radii[-1]:.3g} beyond the drawn ones"
            )
        try:
            fits.append(fit(DiskBSpline, stroke.points, stroke.radii, degree, tol))
        except (CurveError, ParameterError) as err:
            raise SVGError(f"{path}: {stroke.name}: {err}") from None
    return Imported(Path(path), strokes, fits, float(tol), height, notes)


def _num(x: float) -> str:
    text = f"{float(x):.10g}"
    return text if any(c in text for c in ".en") else text + ".0"


def _rows(disks: np.ndarray, indent: str = "         ") -> str:
    rows = ["[" + ", ".join(_num(x) for x in row) + "]" for row in disks]
    lines, line = [], ""
    for row in rows:
        if line and len(line) + len(row) + 2 > 88:
            lines.append(line + ",")
            line = indent + row
        else:
            line = row if not line else f"{line}, {row}"
    lines.append(line)
    return "[" + "\n".join(lines) + "]"


def scene_text(imported: Imported, name: str) -> str:
    """A scene file of the imported curves: roots (first two disks) held, radii constant,
    hanging under a load scaled to the drawing, like the ``hair`` template."""
    curves = [f.curve for f in imported.fits]
    pts = np.concatenate([c.disks[:, :2] for c in curves])
    size = float(np.hypot(*np.ptp(pts, axis=0))) or 1.0
    lines = [
        f"# Brought in from {imported.source.name} by `ddbsc import-svg`: one curve per stroked",
        "# subpath, a least-squares fit of its skeleton and half its width (radius) within",
        f"# tol = {imported.tol:.4g}: every drawn disk is within the error below of a disk of the",
        "# curve, so the outlines are too. y points up here (y = height - y in the SVG).",
        "# The keys are in docs/scenes.md. The physics below is a starting point: the first",
        "# two disks of every curve held, radii constant, a load scaled to the drawing.",
        "#",
    ]
    for stroke, f in zip(imported.strokes, imported.fits, strict=True):
        lines.append(
            f"# {stroke.name}: {f.curve.n_disks} disks from {len(stroke.points)} samples, fit "
            f"error {f.error:.3g} (centres {f.center_error:.3g}, radii {f.radius_error:.3g})"
        )
    lines += [
        "",
        "[scene]",
        f"name = {_quote(name)}",
        f'description = "strokes of {imported.source.name}"',
        "",
        "[material]",
        "mu = 1",
        "gamma = 3",
        "alpha = 2",
        "beta = 6",
        "",
        "[simulation]",
        "dt = 0.02",
        "duration = 1.0",
        "",
        "[output]",
        "every = 2",
        "",
        "[[constraints]]",
        'type = "fix_disks"',
        "disks = [0, 1]",
        'coords = "xyr"',
        "",
        "[[constraints]]",
        'type = "constant_radii"',
        "",
        "[[forces]]",
        'type = "gravity"',
        f"g = [0, {_num(-6.0 * size)}]",
    ]
    for stroke, f in zip(imported.strokes, imported.fits, strict=True):
        c = f.curve
        lines += [
            "",
            "[[curves]]",
            f"name = {_quote(stroke.name)}",
            f"degree = {c.degree}",
            "knots = [" + ", ".join(_num(t) for t in c.knots) + "]",
            f"disks = {_rows(c.disks)}",
        ]
    return "\n".join(lines) + "\n"


def _quote(text: str) -> str:
    import json

    return json.dumps(text)


__all__ = ["Imported", "SVGError", "Stroke", "import_svg", "read_strokes", "scene_text"]
