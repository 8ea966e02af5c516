"""Drawing the frames of runs: pyvista off-screen, or matplotlib where that is impossible
(no OpenGL); one panel per run, side by side; the energy plot.

A frame is a dict of ``meshio.Mesh`` by series (``region``, ``outline``, ``skeleton``,
``disks``) as :func:`ddbsc.output.reader.read_frame` reads them; pictures are RGB(A)
arrays of shape (h, w, 3 or 4), ``uint8``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..export import atomic_write
from ..reader import Series, quiet_vtk
from .style import DISKS, PANEL_PIXELS, REGION, SKELETON, Style

_RING = np.linspace(0.0, 2 * np.pi, 49)


def disk_circles(mesh) -> list[np.ndarray]:
    """The control circles of a frame's disks mesh as closed polylines (49, 2) each.

    Reads the disks as vertices with a ``radius``, or as the line loops of the circles
    (the disks series of the 0.1 run-folder format).
    """
    pts = mesh.points[:, :2]
    if "vertex" not in {c.type for c in mesh.cells}:  # the circles as line loops
        segs = mesh.points[mesh.cells[0].data][:, :, :2]
        return list(segs)
    ring = np.stack([np.cos(_RING), np.sin(_RING)], -1)
    radius = np.asarray(mesh.point_data["radius"], dtype=float).ravel()
    return list(pts[:, None, :] + radius[:, None, None] * ring)


def bounds(runs: list[Series], margin: float = 0.06) -> tuple[float, float, float, float]:
    """``(xmin, xmax, ymin, ymax)`` enclosing every frame of every run, with a margin."""
    return frame_bounds([f for r in runs for f in r.frames], margin)


def frame_bounds(frames: list[dict], margin: float = 0.06) -> tuple[float, float, float, float]:
    """``(xmin, xmax, ymin, ymax)`` enclosing frames (meshio meshes by series), with a margin."""
    parts = []
    for f in frames:
        parts.append(f["region"].points[:, :2])
        d = f["disks"]
        if "radius" in d.point_data and "vertex" in {c.type for c in d.cells}:
            rad = np.asarray(d.point_data["radius"], dtype=float).ravel()[:, None]
            parts += [d.points[:, :2] - rad, d.points[:, :2] + rad]
        else:
            parts.append(d.points[:, :2])
    pts = np.concatenate(parts)
    (x0, y0), (x1, y1) = pts.min(axis=0), pts.max(axis=0)
    pad = margin * max(x1 - x0, y1 - y0, 1e-12)
    return x0 - pad, x1 + pad, y0 - pad, y1 + pad


def _frame(run: Series, k: int) -> dict:
    """Frame ``k`` of a run, holding its last frame if it has fewer."""
    return run.frames[min(k, len(run.frames) - 1)]


def _by_curve(points: np.ndarray, curve: np.ndarray) -> list[tuple[int, np.ndarray]]:
    """``points`` grouped by their ``curve`` index, in the order of the indices, each
    group in its points' order: (curve, points). One sort, not a pass per curve (a frame of
    10,000 blades took minutes that way)."""
    curve = np.asarray(curve).ravel()
    order = np.argsort(curve, kind="stable")
    ids, starts = np.unique(curve[order], return_index=True)
    groups = np.split(points[order], starts[1:])
    return [(int(c), g) for c, g in zip(ids, groups, strict=True)]


def outlines(mesh) -> list[tuple[int, np.ndarray]]:
    """The closed outline polygons of a frame's outline mesh: (curve, points (n, 2))."""
    return _by_curve(mesh.points[:, :2], mesh.point_data["curve"])


def window(box) -> tuple[int, int]:
    """Pixels (w, h) of a panel showing ``box``: 640 for its longer side, 240 at least, even."""
    x0, x1, y0, y1 = box
    aspect = (y1 - y0) / (x1 - x0)
    width = PANEL_PIXELS if aspect <= 1 else PANEL_PIXELS / aspect
    height = width * aspect
    return int(max(width, 240)) // 2 * 2, int(max(height, 240)) // 2 * 2


def _fit(box, w: int, h: int):
    """The box grown about its centre to the aspect of a ``w x h`` panel."""
    x0, x1, y0, y1 = box
    cx, cy = (x0 + x1) / 2, (y0 + y1) / 2
    half_w, half_h = (x1 - x0) / 2, (y1 - y0) / 2
    if half_w / half_h < w / h:
        half_w = half_h * w / h
    else:
        half_h = half_w * h / w
    return cx - half_w, cx + half_w, cy - half_h, cy + half_h


def _shows(window, shape, panel, pixels: int = 4) -> bool:
    """True if the box ``shape`` covers at least ``pixels`` of the ``panel`` (w, h) that
    shows ``window`` (both (xmin, xmax, ymin, ymax)), in both directions."""
    (wx0, wx1, wy0, wy1), (sx0, sx1, sy0, sy1) = window, shape
    across = (min(wx1, sx1) - max(wx0, sx0)) / (wx1 - wx0) * panel[0]
    up = (min(wy1, sy1) - max(wy0, sy0)) / (wy1 - wy0) * panel[1]
    return bool(across >= pixels and up >= pixels)


def _has_colour(image: np.ndarray, colour: str, tol: int = 40) -> bool:
    """True if some pixel of an RGB(A) image is within ``tol`` of ``colour`` (``"#rrggbb"``)."""
    rgb = np.array([int(colour[i : i + 2], 16) for i in (1, 3, 5)])
    return bool(np.any(np.all(np.abs(image[..., :3].astype(int) - rgb) < tol, axis=-1)))


def _rgb255(color: str) -> np.ndarray:
    return np.array([int(color[i : i + 2], 16) for i in (1, 3, 5)], dtype=np.uint8)


# -- pyvista --------------------------------------------------------------------------------
def _polylines(pv, loops: list[np.ndarray], closed: bool, z: float = 0.0):
    """Polylines through the given point lists (closed: back to the first point) at height
    ``z`` (lines above the region, towards the camera, are never hidden by it)."""
    pts, cells, offset = [], [], 0
    for loop in loops:
        n = len(loop)
        pts.append(loop[:, :2])
        ids = list(range(offset, offset + n)) + ([offset] if closed else [])
        cells += [len(ids), *ids]
        offset += n
    points = np.column_stack([np.concatenate(pts), np.full(offset, z)])
    return pv.PolyData(points, lines=np.array(cells))


def draw_pyvista(runs: list[Series], box, n: int, size, style: Style) -> list[np.ndarray]:
    """``n`` pictures (h, w, 3 or 4) of the runs side by side, drawn by pyvista off-screen.

    Raises
    ------
    RuntimeError
        Where the first picture shows no region that should be there (a broken OpenGL).
    """
    import pyvista as pv

    pv.OFF_SCREEN = True
    quiet_vtk()
    w, h = size
    panel = (w // len(runs), h)
    plotter = pv.Plotter(off_screen=True, shape=(1, len(runs)), window_size=(w, h))
    transparent = style.background is None
    plotter.set_background(style.background or "black")
    plotter.enable_anti_aliasing("ssaa")  # smooth edges (and alpha for compositing)
    lw = 2.0  # supersampling draws lines at twice the resolution: twice the width
    x0, x1, y0, y1 = _fit(box, *panel)
    centre = ((x0 + x1) / 2, (y0 + y1) / 2, 0.0)
    lift = 1e-3 * (x1 - x0)
    fills = {(i, c) for i, r in enumerate(runs) for c in range(max(1, len(r.colors)))}
    fill_colours = {style.fill(runs[i].colors, c) for i, c in fills} | {REGION}
    # a broken OpenGL context can render nothing without raising: the first picture must
    # show a region, where one is in the window by at least a few pixels (a --view may
    # frame empty space)
    expected = any(_shows((x0, x1, y0, y1), frame_bounds([r.frames[0]], 0.0), panel)
                   for r in runs)  # fmt: skip
    images = []
    try:
        for k in range(n):
            for i, run in enumerate(runs):
                plotter.subplot(0, i)
                frame = _frame(run, k)
                region = pv.from_meshio(frame["region"])
                curve = np.asarray(region.point_data["curve"]).astype(int).ravel()
                colours = np.array(
                    [_rgb255(style.fill(run.colors, c)) for c in range(curve.max() + 1)]
                )
                region.point_data["rgb"] = colours[curve]
                plotter.add_mesh(
                    region, name="region", scalars="rgb", rgb=True, lighting=False, render=False
                )
                loops = outlines(frame["outline"])
                outline = _polylines(pv, [p for _, p in loops], closed=True, z=lift)
                strokes = np.array([_rgb255(style.stroke(run.colors, c)) for c, _ in loops])
                outline.cell_data["rgb"] = strokes
                plotter.add_mesh(
                    outline,
                    name="outline",
                    scalars="rgb",
                    rgb=True,
                    line_width=lw * (3 if style.debug else 2),
                    render=False,
                )
                if style.debug:
                    skeleton = frame["skeleton"]
                    by_curve = _by_curve(skeleton.points, skeleton.point_data["curve"])
                    lines = [pts for _, pts in by_curve]
                    plotter.add_mesh(
                        _polylines(pv, lines, closed=False, z=2 * lift),
                        name="skeleton",
                        color=SKELETON,
                        line_width=lw * 2,
                        render=False,
                    )
                    plotter.add_mesh(
                        _polylines(pv, disk_circles(frame["disks"]), closed=False, z=3 * lift),
                        name="disks",
                        color=DISKS,
                        line_width=lw * 1.5,
                        render=False,
                    )
                    title = f"{run.label}  t = {run.times[min(k, len(run.times) - 1)]:.3f} s"
                    plotter.add_text(
                        title.strip(), font_size=9, color=style.text, name="title", render=False
                    )
                plotter.camera.focal_point = centre
                plotter.camera.position = (centre[0], centre[1], 10.0 * (x1 - x0))
                plotter.camera.up = (0.0, 1.0, 0.0)
                plotter.enable_parallel_projection()
                plotter.camera.parallel_scale = (y1 - y0) / 2
            plotter.render()
            image = plotter.screenshot(None, transparent_background=transparent, return_img=True)
            if k == 0 and expected and not any(_has_colour(image, c) for c in fill_colours):
                raise RuntimeError("pyvista rendered an empty picture")
            images.append(np.ascontiguousarray(image))
    finally:
        plotter.close()
    return images


# -- matplotlib -------------------------------------------------------------------------------
def draw_frame(
    ax, frame: dict, box, scale: float = 1.0, style: Style | None = None, colors=None
) -> None:
    """Draw one frame (meshes by series) on a matplotlib axis.

    ``box`` is ``(x0, x1, y0, y1)``; ``scale`` multiplies the line widths; ``style``
    (default debug, the paper's) and the curves' ``colors`` as in :class:`Style`.
    """
    from matplotlib.collections import LineCollection

    style = style or Style()
    ax.set_facecolor(style.background or (0, 0, 0, 0))
    for curve, poly in outlines(frame["outline"]):
        ax.fill(poly[:, 0], poly[:, 1], color=style.fill(colors, curve), zorder=1, lw=0)
        closed = np.vstack([poly, poly[:1]])
        lw = (2 if style.debug else 1.5) * scale
        ax.plot(closed[:, 0], closed[:, 1], color=style.stroke(colors, curve), lw=lw, zorder=2)
    if style.debug:
        mesh = frame["skeleton"]
        segs = mesh.points[mesh.cells[0].data][:, :, :2]
        ax.add_collection(LineCollection(segs, colors=SKELETON, linewidths=1.5 * scale, zorder=3))
        circles = disk_circles(frame["disks"])
        ax.add_collection(LineCollection(circles, colors=DISKS, linewidths=1.0 * scale, zorder=3))
    ax.set_xlim(box[0], box[1])
    ax.set_ylim(box[2], box[3])
    ax.set_aspect("equal")
    ax.axis("off")


def draw_matplotlib(runs: list[Series], box, n: int, size, style: Style) -> list[np.ndarray]:
    """``n`` pictures (h, w, 3 or 4) of the runs side by side, drawn by matplotlib (Agg)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    w, h = size
    dpi = 100
    panel = _fit(box, w // len(runs), h)
    images = []
    for k in range(n):
        fig = plt.figure(figsize=(w / dpi, h / dpi), dpi=dpi)
        fig.patch.set_facecolor(style.background or (0, 0, 0, 0))
        for i, run in enumerate(runs):
            ax = fig.add_axes((i / len(runs), 0.0, 1.0 / len(runs), 1.0))
            draw_frame(ax, _frame(run, k), panel, style=style, colors=run.colors)
            ax.set_xlim(panel[0], panel[1])
            ax.set_ylim(panel[2], panel[3])
            if style.debug:
                t = run.times[min(k, len(run.times) - 1)]
                ax.text(
                    0.02,
                    0.98,
                    f"{run.label}  t = {t:.3f} s".strip(),
                    color=style.text,
                    fontsize=9,
                    transform=ax.transAxes,
                    va="top",
                )
        fig.canvas.draw()
        image = np.asarray(fig.canvas.buffer_rgba()).copy()
        plt.close(fig)
        images.append(image if style.background is None else image[..., :3].copy())
    return images


def energy_plot(runs: list[Series], path: Path) -> Path | None:
    """Energies against time from each run's ``energies.csv`` (one panel per run)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    runs = [r for r in runs if len(r.energies.get("time", ()))]
    if not runs:
        return None
    fig, axes = plt.subplots(1, len(runs), figsize=(5 * len(runs), 3.6), squeeze=False)
    for ax, run in zip(axes[0], runs, strict=True):
        e = run.energies
        for key in ("kinetic", "potential", "total", "dissipated", "work"):
            if key in e:
                ax.plot(e["time"], e[key], label=key, lw=2 if key == "total" else 1)
        for key in ("tension", "rigidity"):
            if key in e:
                ax.plot(e["time"], e[key], label=key, lw=1, ls="--")
        ax.set_xlabel("time [s]")
        ax.set_ylabel("energy")
        ax.set_title(f"{run.summary.get('scene', '')} {run.label}".strip())
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.tight_layout()
    atomic_write(path, lambda tmp: fig.savefig(tmp, dpi=110, format="png"))
    plt.close(fig)
    return path
