"""Rendering an output folder: PNG frames, GIF, energy plot, SVGs; sweeps; the fallback."""

from __future__ import annotations

import json
import warnings

import numpy as np
import pytest

from ddbsc import DiskBSpline, cli
from ddbsc.output import reader, render
from ddbsc.output.export import FrameWriter, write_json
from ddbsc.output.render import draw

pytest.importorskip("matplotlib")
iio = pytest.importorskip("imageio.v3")


def fake_run(folder, n_frames=3, lift=0.0):
    """An output folder like ``ddbsc run`` writes, from hand-made curves."""
    base = np.array([[0, 0, 0.1], [1, 0, 0.15], [2, 0, 0.15], [3, 0, 0.1]], dtype=float)
    writer = FrameWriter(folder, grid=(21, 5))
    times = []
    for k in range(n_frames):
        disks = base.copy()
        disks[1:3, 1] -= (0.2 + lift) * k
        writer.write(0.1 * k, [DiskBSpline(disks)], step=k)
        times.append(0.1 * k)
    energies = {"time": times, "step": list(range(n_frames))}
    for key in ("kinetic", "potential", "dissipated", "work", "total"):
        energies[key] = list(np.linspace(0, 1, n_frames))
    write_json(folder / "summary.json", {"scene": "fake", "energies": energies})
    return folder


def check_outputs(folder, n_frames):
    out = folder / "render"
    pngs = sorted(out.glob("frame_*.png"))
    assert len(pngs) == n_frames
    first = iio.imread(pngs[0])
    gif = iio.imread(out / "animation.gif", index=None)
    assert gif.shape[0] == n_frames
    assert (out / "energy.png").is_file()
    return first


@pytest.mark.parametrize("backend", ["pyvista", "matplotlib"])
def test_render_single_run(tmp_path, backend):
    if backend == "pyvista":
        pytest.importorskip("pyvista")
    folder = fake_run(tmp_path / "run")
    written = render.render(folder, backend=backend)
    image = check_outputs(folder, 3)
    assert len(written["svg"]) == 4  # 3 frames and animation.svg
    # paper style: dark background, and the region's pink somewhere in the picture
    assert np.all(image[0, -1, :3] < 60)
    pink = np.array([0xF4, 0xA6, 0xC0])
    assert np.any(np.all(np.abs(image[..., :3].astype(int) - pink) < 40, axis=-1))
    svg = (folder / "render" / "svg" / "frame_0002.svg").read_text()
    assert svg.count("<path") == 1


def test_sweep_is_drawn_as_side_by_side_panels(tmp_path):
    runs = [("a=1", 0.0), ("a=2", 0.2)]
    for label, lift in runs:
        fake_run(tmp_path / label, n_frames=2 if label == "a=1" else 3, lift=lift)
    write_json(tmp_path / "sweep.json", {"runs": [{"label": r, "dir": r} for r, _ in runs]})
    render.render(tmp_path, backend="matplotlib")
    wide = check_outputs(tmp_path, 3)  # the shorter run holds its last frame
    single = fake_run(tmp_path / "single", n_frames=1)
    render.render(single, backend="matplotlib")
    narrow = iio.imread(single / "render" / "frame_0000.png")
    assert wide.shape[1] == pytest.approx(2 * narrow.shape[1], abs=4)
    assert len(list((tmp_path / "render" / "svg" / "a=2").glob("*.svg"))) == 3


def test_fallback_to_matplotlib_with_a_warning(tmp_path, monkeypatch):
    def no_opengl(*args, **kwargs):
        raise RuntimeError("no OpenGL context")

    monkeypatch.setattr(render, "draw_pyvista", no_opengl)
    folder = fake_run(tmp_path)
    with pytest.warns(RuntimeWarning, match="matplotlib instead"):
        render.render(folder)
    check_outputs(folder, 3)


def test_render_command_reports_the_fallback(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(render, "draw_pyvista", lambda *a: (_ for _ in ()).throw(OSError("no GL")))
    assert cli.main(["render", str(fake_run(tmp_path))]) == 0
    err = capsys.readouterr().err
    assert err.startswith("ddbsc: warning: pyvista cannot render here (OSError: no GL)")


def test_render_command(tmp_path, capsys):
    folder = fake_run(tmp_path)
    assert cli.main(["render", str(folder), "--backend", "matplotlib"]) == 0
    out = capsys.readouterr().out
    assert "3 PNG frames" in out and "3 SVG outlines" in out and "animation.svg" in out
    empty = tmp_path / "empty"
    empty.mkdir()
    assert cli.main(["render", str(empty)]) == 2
    assert "no region.pvd" in capsys.readouterr().err
    assert json.loads((folder / "summary.json").read_text())["scene"] == "fake"


@pytest.mark.parametrize(
    "damage", ["pvd-not-xml", "vtu-not-vtk", "summary-not-json", "gone", "energies-not-csv"]
)
def test_damaged_output_folders_give_render_errors(tmp_path, damage):
    folder = fake_run(tmp_path)
    target = {
        "pvd-not-xml": folder / "outline.pvd",
        "vtu-not-vtk": folder / "frame_0001_region.vtu",
        "summary-not-json": folder / "summary.json",
        "gone": folder / "frame_0002_disks.vtu",
        "energies-not-csv": folder / "energies.csv",
    }[damage]
    if damage == "gone":
        target.unlink()
    elif damage == "energies-not-csv":
        target.write_text("step,time,frame,kinetic\n0,0.0,0,1.0\n1,x,,2\n3\n")
    else:
        target.write_text("this is not what it should be {")
    with pytest.raises(render.RenderError, match=target.name):
        render.render(folder, backend="matplotlib")


def test_sweep_that_stopped_early_renders_the_runs_it_has(tmp_path):
    fake_run(tmp_path / "a=1")
    write_json(tmp_path / "sweep.json", {"runs": [{"label": r, "dir": r} for r in ("a=1", "a=2")]})
    with pytest.warns(RuntimeWarning, match="left out"):
        written = render.render(tmp_path, backend="matplotlib")
    assert len(written["png"]) == 3


# -- for animators: timing, video, size, style, background, colours --------------------------
def gif_durations(path):
    from PIL import Image

    durations = []
    with Image.open(path) as im:
        for k in range(im.n_frames):
            im.seek(k)
            durations.append(im.info["duration"])
    return durations


def test_playback_is_real_time_by_default():
    indices, durations = render.playback([0.0, 0.1, 0.2, 0.3], speed=1.0)
    assert indices == [0, 1, 2, 3] and np.allclose(durations, 0.1)
    indices, durations = render.playback([0.0, 0.1, 0.2, 0.3], speed=0.5, fps=20)
    assert indices == [0] * 4 + [1] * 4 + [2] * 4 + [3] and np.allclose(durations, 0.05)
    fine = np.arange(0, 1.0001, 0.004)  # frames every 4 ms: resampled at 50 per second
    indices, durations = render.playback(fine)
    assert len(indices) == 51 and np.allclose(durations, 0.02) and indices[-1] == 250


def test_gif_and_video_play_in_simulated_time(tmp_path):
    folder = fake_run(tmp_path / "run", n_frames=5)  # t = 0 ... 0.4
    video = tmp_path / "run.mp4"
    render.render(folder, backend="matplotlib", video=video, size=(320, 240))
    assert sum(gif_durations(folder / "render" / "animation.gif")) == 500  # 0.4 s + 0.1 s
    import imageio_ffmpeg

    reader = imageio_ffmpeg.read_frames(str(video))
    meta = next(reader)
    frames = list(reader)
    assert meta["size"] == (320, 240) and meta["fps"] == 30.0
    assert len(frames) == 13  # 0.4 s at 30 per second, and the first
    assert abs(meta["duration"] - 13 / 30) < 0.02
    render.render(folder, backend="matplotlib", speed=2.0, fps=10)
    assert gif_durations(folder / "render" / "animation.gif") == [100, 100, 100]


def test_clean_style_size_colours_and_transparency(tmp_path):
    folder = fake_run(tmp_path / "run")
    summary = json.loads((folder / "summary.json").read_text())
    write_json(folder / "summary.json", summary | {"colors": ["#2060e0"]})
    render.render(
        folder, backend="matplotlib", size=(400, 300), style="clean", background="transparent"
    )
    image = iio.imread(folder / "render" / "frame_0001.png")
    assert image.shape == (300, 400, 4)
    assert image[0, 0, 3] == 0 and image[..., 3].max() == 255  # alpha: shape on nothing
    solid = image[image[..., 3] == 255][:, :3].astype(int)
    blue = np.all(np.abs(solid - [0x20, 0x60, 0xE0]) < 30, axis=-1)
    red = np.all(np.abs(solid - [0xFF, 0x30, 0x30]) < 60, axis=-1)
    assert blue.sum() > 100 and red.sum() == 0  # the scene's colour, no control circles
    svg = (folder / "render" / "animation.svg").read_text()
    assert 'fill="#2060e0"' in svg and "<rect" not in svg and "<animate" in svg
    webm = tmp_path / "alpha.webm"
    render.render(folder, backend="matplotlib", style="clean", background="transparent", video=webm)
    import imageio_ffmpeg

    reader = imageio_ffmpeg.read_frames(
        str(webm), pix_fmt="rgba", bits_per_pixel=32, input_params=["-c:v", "libvpx-vp9"]
    )
    meta = next(reader)
    first = np.frombuffer(next(reader), np.uint8).reshape(meta["size"][1], meta["size"][0], 4)
    assert first[0, 0, 3] < 10 and first[..., 3].max() > 240


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--size", "641x480"], "even numbers"),
        (["--size", "big"], "not WIDTHxHEIGHT"),
        (["--background", "#zz0000"], "not a colour"),
        (["--video", "x.avi"], "must end in .mp4, .webm, .mov"),
        (["--video", "x.mp4", "--background", "transparent"], "no alpha channel"),
        (["--speed", "0"], "speed must be a number > 0"),
        (["--view", "3,1,0,1"], "XMIN must be below XMAX"),
        (["--view", "-1,2,3"], "not XMIN,XMAX,YMIN,YMAX"),
        (["--view=0,1,0,nan"], "must be finite"),
        (["--view", "-inf,0,0,1"], "must be finite"),
        (["--view=-1e308,1e308,-1,1"], "too large a window"),
        (["--view=0,5e-324,0,1"], "height / width must lie"),
        (["--view", "0,1000,0,0.01"], "height / width must lie"),
    ],
)
def test_render_options_that_cannot_be_honoured_exit_2(tmp_path, capsys, args, message):
    folder = fake_run(tmp_path / "run", n_frames=2)
    assert cli.main(["render", str(folder), "--backend", "matplotlib", *args]) == 2
    err = capsys.readouterr().err
    assert err.startswith("ddbsc: error: ") and message in err and len(err.splitlines()) == 1


def test_view_frames_the_window_given(tmp_path, capsys):
    """``--view XMIN,XMAX,YMIN,YMAX``: the pictures show that window (their aspect without
    ``--size``), a minus sign first included; the SVGs are scaled to it."""
    folder = fake_run(tmp_path / "run")
    # the fake strip spans x in [-0.1, 3.1]; its left part only, 2 x 1 scene units
    assert cli.main(["render", str(folder), "--backend", "matplotlib", "-q",
                     "--view", "-0.5,1.5,-1.0,0.0"]) == 0  # fmt: skip
    image = iio.imread(folder / "render" / "frame_0000.png")
    assert image.shape[1] == 2 * image.shape[0]  # the window's aspect
    pink = np.all(np.abs(image[..., :3].astype(int) - [0xF4, 0xA6, 0xC0]) < 20, axis=-1)
    columns = np.flatnonzero(pink.sum(axis=0) >= 3)  # not a stray pixel of the time label
    # the strip's end cap (x = -0.1 of [-0.5, 1.5]) a fifth across; it runs off the right
    assert abs(columns[0] / image.shape[1] - 0.2) < 0.02 and columns[-1] >= image.shape[1] - 2
    rows = np.flatnonzero(pink.sum(axis=1) >= 3)
    assert rows[0] < 0.1 * image.shape[0]  # its top, y = 0.1, above the window's
    svg = (folder / "render" / "svg" / "frame_0000.svg").read_text()
    whole = render.render(folder, backend="matplotlib")["svg"][0].read_text()
    assert svg != whole  # the outlines scaled to the window, not to the run's bounds


def test_a_view_of_empty_space_is_drawn_empty_by_pyvista_without_a_fallback(tmp_path):
    """pyvista's check against a broken OpenGL context (a first picture with no region in
    it) must not take a window framing empty space for one (found in review: a RuntimeError,
    and with backend auto a false fallback warning)."""
    pytest.importorskip("pyvista")
    folder = fake_run(tmp_path / "run", n_frames=2)
    for view in ("100,101,100,101", "-1e12,1e12,-1e12,1e12"):  # empty; the strip sub-pixel
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            render.render(folder, backend="pyvista", view=view)
        image = iio.imread(folder / "render" / "frame_0000.png")
        pink = np.all(np.abs(image[..., :3].astype(int) - [0xF4, 0xA6, 0xC0]) < 20, axis=-1)
        assert pink.sum() < 4


def test_curve_colours_come_from_the_scene(tmp_path):
    from ddbsc.scenes import load_scene, run_scene

    scene = tmp_path / "two.toml"
    scene.write_text(
        """
[material]
mu = 1
alpha = 1
[simulation]
steps = 2
[output]
grid = [21, 5]
[[curves]]
color = "#2060e0"
disks = [[0, 0, 0.2], [1, 0, 0.2], [2, 0, 0.2], [3, 0, 0.2]]
[[curves]]
color = "#e0a010"
disks = [[0, 1, 0.2], [1, 1, 0.2], [2, 1, 0.2], [3, 1, 0.2]]
"""
    )
    (summary,) = run_scene(load_scene(scene), tmp_path / "out", progress=False)
    assert summary["colors"] == ["#2060e0", "#e0a010"]
    render.render(tmp_path / "out", backend="matplotlib", style="clean")
    image = iio.imread(tmp_path / "out" / "render" / "frame_0002.png")[..., :3].astype(int)
    for colour in ([0x20, 0x60, 0xE0], [0xE0, 0xA0, 0x10]):
        assert np.all(np.abs(image - colour) < 30, axis=-1).sum() > 500
    assert np.all(image[0, 0] == 255)  # clean: white background


def test_frames_read_by_vtk_are_what_meshio_reads(tmp_path):
    """The fast reader (VTK's, through pyvista) gives meshio's mesh: points, cell blocks
    (the region mixes quads and the caps' triangles), point, cell and field data."""
    import meshio

    pytest.importorskip("pyvista")
    fake_run(tmp_path, n_frames=1)
    files = sorted(tmp_path.glob("frame_0000_*.vtu"))
    assert len(files) == 4
    for path in files:
        fast, plain = reader._read_with_vtk(path), meshio.read(path)
        assert fast is not None, path.name
        np.testing.assert_array_equal(fast.points, plain.points)
        assert [c.type for c in fast.cells] == [c.type for c in plain.cells], path.name
        for a, b in zip(fast.cells, plain.cells, strict=True):
            np.testing.assert_array_equal(a.data, b.data)
        for data in ("point_data", "cell_data", "field_data"):
            x, y = getattr(fast, data), getattr(plain, data)
            assert set(x) == set(y), (path.name, data)
            for key in y:
                np.testing.assert_array_equal(np.concatenate([np.ravel(v) for v in x[key]])
                                              if data == "cell_data" else x[key],
                                              np.concatenate([np.ravel(v) for v in y[key]])
                                              if data == "cell_data" else y[key])  # fmt: skip
    (tmp_path / "broken.vtu").write_text("<VTKFile")
    assert reader._read_with_vtk(tmp_path / "broken.vtu") is None  # meshio names the fault


def test_points_grouped_by_curve_as_one_mask_per_curve_would():
    rng = np.random.default_rng(3)
    curve = rng.integers(0, 7, 500)
    points = rng.random((500, 2))
    grouped = draw._by_curve(points, curve)
    assert [c for c, _ in grouped] == sorted(set(curve.tolist()))
    for c, pts in grouped:
        np.testing.assert_array_equal(pts, points[curve == c])


def test_svg_path_is_the_point_by_point_format():
    from ddbsc.output.export import _svg_path

    pts = np.random.default_rng(4).random((37, 2)) * 3 - 1
    bounds, scale = (-1.0, 2.0, -1.0, 2.0), 123.4
    for digits in (1, 2):
        f = f"{{:.{digits}f}} {{:.{digits}f}}"
        sx, sy = (pts[:, 0] - bounds[0]) * scale, (bounds[3] - pts[:, 1]) * scale
        want = "M " + " L ".join(f.format(a, b) for a, b in zip(sx, sy, strict=True)) + " Z"
        assert _svg_path(pts, bounds, scale, digits) == want
