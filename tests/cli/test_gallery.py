"""docs/gallery.md is what ``tools/gallery.py`` writes, and every built-in scene has its
picture there (the pictures are checked, not rendered again: that takes minutes)."""

from __future__ import annotations

import struct

import pytest

from ddbsc.scenes import builtin_scenes
from tools import gallery

#: The largest picture committed, in bytes.
MAX_BYTES = 60_000


def png_size(data: bytes) -> tuple[int, int]:
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and data[12:16] == b"IHDR"
    return struct.unpack(">II", data[16:24])


def test_gallery_md_is_what_the_command_writes():
    assert gallery.DOC.read_text() == gallery.markdown(), (
        "docs/gallery.md is out of date: .venv/bin/python tools/gallery.py"
    )


@pytest.mark.parametrize("name", builtin_scenes())
def test_every_builtin_scene_has_a_small_picture_and_a_row(name):
    path = gallery.picture(name)
    assert path.is_file(), f"no {path}: .venv/bin/python tools/gallery.py {name}"
    data = path.read_bytes()
    assert png_size(data) == gallery.SIZE
    assert 1_000 < len(data) <= MAX_BYTES
    assert f"| `{name}` | ![{name}](gallery/{name}.png) |" in gallery.DOC.read_text()


def test_no_picture_of_a_scene_that_is_not_built_in():
    pictures = {p.stem for p in gallery.PICTURES.glob("*.png")}
    assert pictures == set(builtin_scenes())


def test_the_command_refuses_unknown_scenes(capsys):
    with pytest.raises(SystemExit) as exit_info:
        gallery.main(["no-such-scene"])
    assert exit_info.value.code == 2
    assert "not built-in scenes: no-such-scene" in capsys.readouterr().err


def test_the_readme_shows_every_builtin_scene_with_its_picture():
    readme = (gallery.ROOT / "README.md").read_text()
    assert gallery.readme_table() in readme, (
        "the README's table of built-in scenes is out of date: paste tools.gallery.readme_table()"
    )
