"""Output folders (``ddbsc.output.folder``) and the limits of a run (``ddbsc.limits``)."""

from __future__ import annotations

import os
import re

import pytest

from ddbsc import limits
from ddbsc.output.folder import (
    FolderInUseError,
    FolderLock,
    is_safe_component,
    is_temporary,
    safe_component,
)
from ddbsc.scenes import load_scene
from ddbsc.sweep import variants


@pytest.mark.parametrize(
    ("name", "safe"),
    [
        ("hair", "hair"),
        ("../../../x", "___.._.._x"),
        ("/some/dir", "_some_dir"),
        ("..", "__"),
        (".hidden", "_hidden"),
        ("a\0b", "a_b"),
        ("line\nbreak", "line_break"),
        ("très", "très"),
        ("", "run"),
        ("x" * 300, "x" * 100),
        ("alpha=40,beta=2~2", "alpha=40,beta=2~2"),
    ],
)
def test_safe_component(name, safe):
    assert safe_component(name) == safe
    assert is_safe_component(safe) and os.sep not in safe and safe not in (".", "..")


def test_sweep_labels_are_safe_components():
    sets = {"material.alpha": ["a/b", "a\\b", "a b", 1, 1.0], "x.y": [".."]}
    labels = [label for label, _ in variants(sets)]
    assert len(set(labels)) == len(labels)
    assert all(is_safe_component(label) for label in labels)


def test_only_atomic_write_temporaries_of_owned_files_are_temporary():
    owned = re.compile(r"summary\.json|region\.pvd")
    assert is_temporary(".summary.json.ab_c1234.tmp", owned)
    assert not is_temporary(".notes.txt.ab_c1234.tmp", owned)
    assert not is_temporary(".summary.json.tmp", owned)
    assert not is_temporary(".x.tmp", owned)
    assert not is_temporary(".region.pvd.swp", owned)


def test_a_folder_lock_names_its_holder(tmp_path):
    with FolderLock(tmp_path):
        with pytest.raises(FolderInUseError, match=f"in use by process {os.getpid()} on "):
            FolderLock(tmp_path).acquire()
    with FolderLock(tmp_path):  # released: held again
        pass
    assert not (tmp_path / ".ddbsc.holder.json").exists()


def test_limits_from_the_environment(monkeypatch):
    monkeypatch.setenv("DDBSC_MAX_FRAMES", "5")
    assert limits.FRAMES.value() == 5
    monkeypatch.setenv("DDBSC_MAX_OUTPUT_GB", "2.5")
    assert limits.OUTPUT.value() == 2.5e9
    monkeypatch.setenv("DDBSC_MAX_FRAMES", "inf")
    limits.check(limits.FRAMES, 1e300, "{value} frames", "fewer")
    for bad in ("0", "-1", "nan", "many"):
        monkeypatch.setenv("DDBSC_MAX_FRAMES", bad)
        with pytest.raises(limits.LimitError, match="DDBSC_MAX_FRAMES"):
            limits.FRAMES.value()


def test_a_limit_message_names_estimate_limit_and_variable(monkeypatch):
    monkeypatch.setenv("DDBSC_MAX_OUTPUT_GB", "1")
    with pytest.raises(limits.LimitError) as info:
        limits.check(limits.OUTPUT, 3.2e9, "the run {x} would write about {value}", "save less")
    assert str(info.value) == (
        "the run {x} would write about 3.2 GB, more than the limit of 1 GB; save less, or "
        "raise the limit (DDBSC_MAX_OUTPUT_GB=...)"
    )


@pytest.mark.parametrize(("steps", "every", "frames"), [(1, 1, 2), (10, 3, 5), (9, 3, 4)])
def test_frame_count_is_the_runners(steps, every, frames, tmp_path):
    from ddbsc.scenes import run_scene

    assert limits.frame_count(steps, every) == frames
    scene = load_scene("experiment-1", {"simulation.steps": steps, "output.every": every})
    summary = run_scene(scene, tmp_path, progress=False)[0]
    assert summary["frames"]["count"] == frames


def test_the_estimates_bound_a_real_run(tmp_path):
    """The output estimate is above what a run writes (it is an upper estimate)."""
    from ddbsc.scenes import run_scene

    scene = load_scene("hair", {"simulation.steps": 6, "output.every": 1})
    run = scene.runs[0]
    estimate = limits.run_estimate(run.document, run.steps)
    run_scene(scene, tmp_path, progress=False)
    written = sum(p.stat().st_size for p in tmp_path.iterdir() if p.is_file())
    assert estimate.frames == 7
    assert written <= estimate.output <= 10 * written
