"""The scene reference: docs/scenes.md in sync with the schema, its examples and the README's
run, the JSON Schema agrees with the loader, and `ddbsc new` writes scenes that run."""

from __future__ import annotations

import json
import re
import shlex
import tomllib
from pathlib import Path

import jsonschema
import pytest

from ddbsc import cli
from ddbsc.errors import SceneError
from ddbsc.scenes import builtin_scenes, load_scene, registry, run_scene, scene_path
from ddbsc.scenes.reference import TEMPLATES, example_table, json_schema, markdown, new_scene

ROOT = Path(__file__).resolve().parents[2]
DOC = ROOT / "docs" / "scenes.md"
README = ROOT / "README.md"

BASE = """
[material]
mu = 1
gamma = 0.5
alpha = 1
beta = 0.01

[simulation]
dt = 0.01
steps = 2

[[curves]]
disks = [[0, 0, 0.1], [1, 0.2, 0.1], [2, 0, 0.1], [3, 0.1, 0.1], [4, 0, 0.1]]
"""  # the curve the registered examples are written for (tests/cli/test_registry.py)


def blocks(text: str, language: str) -> list[str]:
    return re.findall(rf"```{language}\n(.*?)```", text, re.S)


def test_docs_scenes_md_is_generated_from_the_schema():
    assert DOC.read_text() == markdown(), (
        "docs/scenes.md is out of date: ddbsc schema --format markdown -o docs/scenes.md"
    )


def test_the_reference_names_every_key_and_type():
    text = markdown()
    for kind in registry.KINDS:
        for name, entry in registry.types(kind).items():
            assert f"### `{name}`" in text
            for key in entry.fields:
                assert f"| `{key}` |" in text, (kind, name, key)
    for key in ("scheme", "inertia", "mass", "dt", "duration", "steps", "grid", "every"):
        assert f"| `{key}` |" in text
    assert "one of `implicit`, `explicit`" in text and "Greville" in text


def run_snippet(tmp_path: Path, text: str, name: str) -> None:
    path = tmp_path / f"{name}.toml"
    path.write_text(text if "[[curves]]" in text else BASE + "\n" + text)
    scene = load_scene(path, {"simulation.steps": 2})
    run_scene(scene, tmp_path / f"{name}-out")


@pytest.mark.parametrize("index", range(len(blocks(DOC.read_text(), "toml"))))
def test_every_toml_example_of_the_reference_runs(tmp_path, index):
    text = blocks(DOC.read_text(), "toml")[index]
    if text.lstrip().startswith("[sweep]"):
        text = (
            BASE + "\n" + text.replace('"material.alpha" = [20, 40]', '"material.alpha" = [1, 2]')
        )
    run_snippet(tmp_path, text, f"example{index}")


def test_every_registered_type_has_its_example_in_the_reference():
    text = DOC.read_text()
    for kind in registry.KINDS:
        for name in registry.types(kind):
            assert "```toml\n" + example_table(kind, name) + "\n```" in text


# -- README ----------------------------------------------------------------------------------
#: ``ddbsc`` lines of the README that a test does not run, and why.
SLOW = {
    "validate": "the full report takes minutes (tests/validation/test_validation.py runs it quick)",
    "bench": "a timing (tests/cli/test_bench.py runs it small)",
    "sweep": "starts a Dask cluster (tests/scenes/test_sweep.py runs sweeps)",
}


def readme_commands() -> list[str]:
    out = []
    for block in blocks(README.read_text(), "bash"):
        for line in block.splitlines():
            line = line.split("  #")[0].strip()
            if line.startswith("ddbsc ") or line.startswith(".venv/bin/ddbsc "):
                out.append(line.removeprefix(".venv/bin/"))
    return out


def test_the_readme_commands_run_in_order(tmp_path, monkeypatch, capsys):
    """The ``ddbsc`` lines of the README's shell blocks, in one folder, one after the other
    (``run`` with ``--steps 2``); the README's Python blocks are tests/cli/test_docs.py's."""
    monkeypatch.chdir(tmp_path)
    (tmp_path / "stroke.svg").write_text((ROOT / "tests/data/svg/variable.svg").read_text())
    ran = 0
    for line in readme_commands():
        argv = shlex.split(line)[1:]
        if argv[0] in SLOW or "--scheduler" in argv:  # a cluster: tests/scenes/test_distributed.py
            continue
        if argv[0] == "run" and "--steps" not in argv:
            argv += ["--steps", "2"]
        code = cli.main(argv)
        assert code == 0, (line, capsys.readouterr().err)
        ran += 1
    assert ran >= 6


# -- JSON Schema -----------------------------------------------------------------------------
@pytest.fixture(scope="module")
def validator():
    schema = json_schema()
    jsonschema.Draft202012Validator.check_schema(schema)
    return jsonschema.Draft202012Validator(schema)


def toml_doc(path: Path) -> dict:
    with open(path, "rb") as fh:
        return tomllib.load(fh)


def test_builtin_scenes_and_templates_fit_the_json_schema(validator, tmp_path):
    docs = [toml_doc(scene_path(name)) for name in builtin_scenes()]
    for template in TEMPLATES:
        path = tmp_path / f"{template}.toml"
        path.write_text(new_scene(template, template))
        docs.append(toml_doc(path))
    for doc in docs:
        errors = list(validator.iter_errors(doc))
        assert not errors, errors[0].message


def test_every_type_example_fits_the_json_schema(validator):
    for kind in registry.KINDS:
        for name in registry.types(kind):
            doc = tomllib.loads(BASE + "\n" + example_table(kind, name))
            assert validator.is_valid(doc), (kind, name)


@pytest.mark.parametrize(
    "change",
    [
        {"simulation": {"speed": 1}},
        {"simulation": {"dt": 0}},
        {"simulation": {"scheme": "leapfrog"}},
        {"simulation": {"grid": "fine"}},
        {"simulation": {"grid": [85]}},
        {"material": {"mu": -1}},
        {"forces": [{"type": "gravity"}]},
        {"forces": [{"type": "wind", "speed": 3}]},
        {"forces": [{"type": "gravity", "g": [0, -1], "profile": {"type": "gust", "rise": 1}}]},
        {"constraints": [{"type": "fix_ends", "coords": "xz"}]},
    ],
)
def test_what_the_loader_refuses_the_json_schema_refuses(validator, tmp_path, change):
    doc = tomllib.loads(BASE) | change
    assert not validator.is_valid(doc)
    path = tmp_path / "bad.toml"
    text = (
        BASE
        + "\n"
        + "\n".join(
            f"[{k}]\n" + "\n".join(f"{kk} = {json.dumps(vv)}" for kk, vv in v.items())
            for k, v in change.items()
            if isinstance(v, dict)
        )
    )
    if all(isinstance(v, dict) for v in change.values()):
        path.write_text(text.replace("[simulation]\ndt = 0.01\nsteps = 2\n", "", 1)
                        if "simulation" in change else text)  # fmt: skip
        with pytest.raises(SceneError):
            load_scene(path)


def test_ddbsc_schema_writes_the_schema(tmp_path, capsys):
    out = tmp_path / "scene.schema.json"
    assert cli.main(["schema", "-o", str(out)]) == 0
    assert json.loads(out.read_text()) == json_schema()
    assert cli.main(["schema", "--format", "markdown"]) == 0
    assert capsys.readouterr().out.endswith(markdown())
    assert cli.main(["schema", "-o", str(tmp_path / "missing" / "x.json")]) == 2
    assert capsys.readouterr().err.startswith("ddbsc: error: cannot write")


# -- ddbsc new ------------------------------------------------------------------------------
@pytest.mark.parametrize("template", TEMPLATES)
def test_new_writes_a_commented_scene_that_runs(tmp_path, monkeypatch, capsys, template):
    monkeypatch.chdir(tmp_path)
    assert cli.main(["new", "mine", "--template", template]) == 0
    text = (tmp_path / "mine.toml").read_text()
    assert text == new_scene("mine", template) and text.count("#") > 5
    scene = load_scene(tmp_path / "mine.toml")
    assert scene.name == "mine"
    assert cli.main(["run", "mine.toml", "--steps", "3", "-o", "out"]) == 0
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["status"] == "completed"
    full = run_scene(scene, tmp_path / "full")[0]  # the whole run, as written
    assert full["status"] == "completed"


def test_new_refuses_to_overwrite_and_bad_names(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert cli.main(["new", "a"]) == 0
    assert cli.main(["new", "a"]) == 2
    assert "a.toml exists; give --force" in capsys.readouterr().err
    assert cli.main(["new", "a", "--force", "--template", "hair"]) == 0
    assert cli.main(["new", "../x y"]) == 2
    assert cli.main(["new", "sub/b.toml"]) == 2  # no such folder
    assert "cannot write sub/b.toml" in capsys.readouterr().err
