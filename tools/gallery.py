"""Write docs/gallery.md and one small picture per built-in scene into docs/gallery/.

    .venv/bin/python tools/gallery.py             # every built-in scene (a few minutes)
    .venv/bin/python tools/gallery.py hair bow    # only these pictures; the page is rewritten

Each scene runs for ``shown_steps(scene)`` steps (at most :data:`SHOWN_TIME` of simulated
time, all of a shorter scene) in a temporary folder; its last frame is drawn with matplotlib
in the debug style of ``ddbsc render`` (skeleton and control circles over the region) at
:data:`SIZE` pixels. The page is :func:`markdown`, a function of the scene files alone, so
that ``tests/cli/test_gallery.py`` can check it without running anything.
"""

from __future__ import annotations

import argparse
import math
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DOC = ROOT / "docs" / "gallery.md"
PICTURES = ROOT / "docs" / "gallery"
#: Width and height of every picture, in pixels.
SIZE = (320, 200)
#: Colours of a picture's palette.
COLORS = 64
#: The simulated time a picture shows at most, in seconds.
SHOWN_TIME = 1.0
#: Scenes shown at another time than min(duration, SHOWN_TIME), and why.
SHOWN_AT = {
    "grass-field": 0.5,  # 10,000 blades: half a second is enough to see the gust bend them
    "turning-head": 1.5,  # the head is half-way through its turn
}

#: Scenes shown in a window (xmin, xmax, ymin, ymax) instead of all they cover, and why.
SHOWN_VIEW = {
    "grass-field": (0.0, 2.0, -0.05, 1.2),  # a few blades of the 200 units wide field
}


def picture(name: str) -> Path:
    """The picture of the built-in scene ``name``."""
    return PICTURES / f"{name}.png"


def shown_steps(name: str) -> tuple[int, float]:
    """The steps a picture's run takes and the simulated time it ends at."""
    from ddbsc.scenes import load_scene

    run = load_scene(name).runs[0]
    steps = min(run.steps, max(1, math.ceil(SHOWN_AT.get(name, SHOWN_TIME) / run.dt - 1e-9)))
    return steps, steps * run.dt


def markdown() -> str:
    """docs/gallery.md: a row per built-in scene with its picture and description."""
    from ddbsc.scenes import builtin_scenes

    lines = [
        "# Gallery of the built-in scenes",
        "",
        "One picture per scene that `ddbsc scenes` lists, each the last frame of a short run",
        "(the time it shows is in the table), drawn as `ddbsc render` draws a frame: the region",
        "filled, its skeleton and the control circles; a sweep's variants side by side.",
        "`ddbsc run NAME -o DIR` runs the whole scene and `ddbsc render DIR` animates it.",
        "",
        "Written by `.venv/bin/python tools/gallery.py` (a few minutes); the test",
        "`tests/cli/test_gallery.py` checks that this page is what the command writes and that",
        "every scene has its picture.",
        "",
        "| scene | picture | what it shows | shown at |",
        "| --- | --- | --- | ---: |",
    ]
    for name, description in builtin_scenes().items():
        steps, time = shown_steps(name)
        image = f"![{name}](gallery/{name}.png)"
        shown = f"t = {time:.3g} s ({steps} steps)"
        if name in SHOWN_VIEW:
            x0, x1, y0, y1 = SHOWN_VIEW[name]
            shown += f", x from {x0:g} to {x1:g}, y from {y0:g} to {y1:g}"
        lines.append(f"| `{name}` | {image} | {description} | {shown} |")
    return "\n".join(lines) + "\n"


def readme_table() -> str:
    """The README's table of the built-in scenes, a small picture each."""
    from ddbsc.scenes import builtin_scenes

    lines = ["| scene | | what it is |", "| --- | --- | --- |"]
    for name, description in builtin_scenes().items():
        image = f'<img src="docs/gallery/{name}.png" width="160" alt="{name}">'
        lines.append(f"| `{name}` | {image} | {description} |")
    return "\n".join(lines) + "\n"


def render_picture(name: str, out: Path = PICTURES) -> Path:
    """Run the scene ``name`` for :func:`shown_steps` and draw its last frame to a PNG (a
    sweep's runs side by side, each in its own panel)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ddbsc.output.render import draw_frame, frame_bounds, load_output, make_style
    from ddbsc.scenes import load_scene, run_scene

    steps, _ = shown_steps(name)
    scene = load_scene(name, {"simulation.steps": steps, "output.every": steps})
    style = make_style("debug")
    w, h = SIZE
    with tempfile.TemporaryDirectory() as tmp:
        run_scene(scene, tmp, writer="inline")
        runs = load_output(tmp)
        box = SHOWN_VIEW.get(name) or frame_bounds([run.frames[-1] for run in runs])
        box = _grow(box, (w / len(runs), h))
        fig = plt.figure(figsize=(w / 100, h / 100), dpi=100)
        fig.patch.set_facecolor(style.background)
        for k, run in enumerate(runs):
            ax = fig.add_axes((k / len(runs), 0, 1 / len(runs), 1))
            draw_frame(ax, run.frames[-1], box, scale=0.5, style=style, colors=run.colors)
        out.mkdir(parents=True, exist_ok=True)
        path = out / f"{name}.png"
        fig.savefig(path, dpi=100, facecolor=style.background)
        plt.close(fig)
    return small_png(path)


def small_png(path: Path, colors: int = COLORS) -> Path:
    """Rewrite the PNG at ``path`` with a palette of ``colors`` colours (a few times smaller)."""
    from PIL import Image

    with Image.open(path) as image:
        palette = image.convert("RGB").quantize(colors)
    palette.save(path, optimize=True)
    return path


def _grow(box, size):
    """``box`` grown about its centre to the aspect of ``size``."""
    x0, x1, y0, y1 = box
    w, h = x1 - x0, y1 - y0
    aspect = size[1] / size[0]
    if h / w < aspect:
        pad = (w * aspect - h) / 2
        return x0, x1, y0 - pad, y1 + pad
    pad = (h / aspect - w) / 2
    return x0 - pad, x1 + pad, y0, y1


def main(argv: list[str] | None = None) -> int:
    from ddbsc.scenes import builtin_scenes

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("scenes", nargs="*", help="only these scenes' pictures (default: all)")
    args = parser.parse_args(argv)
    names = args.scenes or list(builtin_scenes())
    unknown = sorted(set(names) - set(builtin_scenes()))
    if unknown:
        parser.error(f"not built-in scenes: {', '.join(unknown)}")
    for name in names:
        path = render_picture(name)
        print(f"{path.relative_to(ROOT)}: {path.stat().st_size / 1000:.1f} kB", flush=True)
    DOC.write_text(markdown())
    print(f"wrote {DOC.relative_to(ROOT)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
