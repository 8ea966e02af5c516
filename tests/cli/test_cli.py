"""The ``ddbsc`` command, called in-process: exit codes and messages."""

from __future__ import annotations

import importlib.machinery
import json
import subprocess
import sys
import types
from pathlib import Path

import pytest

from ddbsc import cli
from ddbsc.cli import run as run_command
from ddbsc.cli import validate as validate_command
from ddbsc.output.energies import read_energies
from ddbsc.output.export import SERIES, read_pvd
from ddbsc.scenes import builtin_scenes

GOOD = """
[material]
mu = 1
gamma = 1
alpha = 1

[simulation]
dt = 0.01
steps = 4

[[curves]]
disks = [[0, 0, 0.05], [1, 0, 0.05], [2, 0, 0.05], [3, 0, 0.05], [4, 0, 0.05]]

[[constraints]]
type = "fix_ends"

[[constraints]]
type = "constant_radii"

[[forces]]
type = "gravity"
g = [0, -1]
"""


def run(capsys, *argv):
    code = cli.main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def scene_file(tmp_path, text):
    path = tmp_path / "scene.toml"
    path.write_text(text)
    return path


def test_scenes_lists_names_and_descriptions(capsys):
    code, out, _ = run(capsys, "scenes")
    assert code == 0
    for name, description in builtin_scenes().items():
        assert any(line.startswith(name) and description in line for line in out.splitlines())


def test_run_writes_frames_and_summary(capsys, tmp_path):
    out_dir = tmp_path / "out"
    code, out, err = run(capsys, "run", str(scene_file(tmp_path, GOOD)), "-o", str(out_dir))
    assert code == 0, err
    assert "wrote 5 frames" in out
    assert err == ""  # stderr is not a terminal here: no bar, and no log line by default
    code, out, err = run(capsys, "-v", "run", str(scene_file(tmp_path, GOOD)), "-o", str(out_dir))
    assert code == 0 and "ddbsc: info: scene: 4/4 steps" in err  # progress logged with -v
    assert len(read_pvd(out_dir / "region.pvd")) == 5
    assert json.loads((out_dir / "summary.json").read_text())["status"] == "completed"


def test_run_overrides(capsys, tmp_path):
    out_dir = tmp_path / "out"
    args = ["run", str(scene_file(tmp_path, GOOD)), "-o", str(out_dir), "-q"]
    code, _, err = run(capsys, *args, "--steps", "6", "--dt", "0.02", "--every", "3")
    assert code == 0 and err == ""
    summary = json.loads((out_dir / "summary.json").read_text())
    assert summary["parameters"]["dt"] == 0.02
    assert summary["frames"]["count"] == 3 and summary["final"]["step"] == 6
    energies = read_energies(out_dir / "energies.csv")
    assert energies["step"][energies["frame"] >= 0].tolist() == [0, 3, 6]


@pytest.mark.parametrize(
    ("old", "new", "expected"),
    [
        ("[simulation]", "[simulation]\nspeed = 2", "simulation.speed: unknown key"),
        ("steps = 4", 'steps = "four"', "simulation.steps: must be an integer, got string"),
        ("dt = 0.01", "dt = 0.0", "simulation.dt: must be > 0, got 0.0"),
        ("dt = 0.01", "dt = -1", "simulation.dt: must be > 0"),
        ("g = [0, -1]", "g = [0, -1", "invalid TOML"),
        ("[[forces]]", "[[forces]]\nkind = 1", "forces[0].kind: unknown key"),
    ],
)
def test_bad_scene_files_exit_2_with_one_message(capsys, tmp_path, old, new, expected):
    path = scene_file(tmp_path, GOOD.replace(old, new, 1))
    code, out, err = run(capsys, "run", str(path), "-o", str(tmp_path / "out"))
    assert code == 2
    assert expected in err and str(path) in err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1


def test_malformed_toml_names_the_line(capsys, tmp_path):
    text = GOOD.replace("alpha = 1", "alpha = 1 1")
    line = text.splitlines().index("alpha = 1 1") + 1
    code, _, err = run(capsys, "run", str(scene_file(tmp_path, text)))
    assert code == 2 and f"line {line}" in err


def test_nonexistent_file_and_bad_arguments(capsys, tmp_path):
    code, _, err = run(capsys, "run", str(tmp_path / "missing.toml"))
    assert code == 2 and "missing.toml: no such scene file" in err
    code, _, err = run(capsys, "run", "experiment-1", "--dt", "-0.5", "-o", str(tmp_path))
    assert code == 2 and "simulation.dt: must be > 0" in err
    code, _, err = run(capsys, "run", "experiment-1", "--steps", "many")
    assert code == 2 and "invalid int value" in err
    code, _, _ = run(capsys, "frobnicate")
    assert code == 2


def test_simulation_error_exits_1_and_keeps_frames(capsys, tmp_path):
    text = GOOD.replace("dt = 0.01", 'dt = 0.05\nscheme = "explicit"').replace(
        "steps = 4", "steps = 40"
    )
    text = text.replace("alpha = 1", "alpha = 1000").replace(
        '[[constraints]]\ntype = "constant_radii"\n', ""
    )
    out_dir = tmp_path / "out"
    code, _, err = run(capsys, "run", str(scene_file(tmp_path, text)), "-o", str(out_dir), "-q")
    assert code == 1
    assert "simulation failed at step" in err and "Traceback" not in err
    assert len(read_pvd(out_dir / "region.pvd")) >= 1
    assert json.loads((out_dir / "summary.json").read_text())["status"] == "failed"


def test_ctrl_c_exits_130_with_finished_frames(capsys, tmp_path, monkeypatch):
    real = run_command.run_scene

    def interrupted(scene, outdir, progress, on_frame):
        def hook(frame):
            on_frame(frame)
            if frame["index"] == 1:
                raise KeyboardInterrupt

        # inline: the writer calls back with each frame at once (a writer process calls
        # back when it has written it, later); a real SIGINT is test_real_sigint_...'s
        return real(scene, outdir, progress, hook, writer="inline")

    monkeypatch.setattr(run_command, "run_scene", interrupted)
    out_dir = tmp_path / "out"
    code, _, err = run(capsys, "run", str(scene_file(tmp_path, GOOD)), "-o", str(out_dir), "-q")
    assert code == 130
    assert "interrupted: 2 finished frames" in err and "Traceback" not in err
    for series in SERIES:
        assert len(read_pvd(out_dir / f"{series}.pvd")) == 2


def test_validate_without_the_suite_exits_2(capsys, monkeypatch, tmp_path):
    """An installed ddbsc has no validation/ beside it: one error line, exit code 2."""
    monkeypatch.setattr(validate_command, "suite_roots", lambda: [tmp_path / "site", tmp_path])
    code, out, err = run(capsys, "validate", "-o", str(tmp_path / "out"))
    assert code == 2 and out == ""
    assert err.startswith("ddbsc: error: the validation suite (validation/report.py) is not in ")
    assert str(tmp_path) in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "out").exists()


def test_validate_finds_the_suite_of_the_checkout(monkeypatch, tmp_path):
    """Beside the ddbsc package of a source checkout (editable install), else in the cwd."""
    checkout = Path(__file__).resolve().parents[2]
    assert validate_command.suite_roots() == [checkout, Path.cwd()]
    assert validate_command.find_suite(validate_command.suite_roots()) == checkout
    assert validate_command.find_suite([tmp_path]) is None
    (tmp_path / "validation").mkdir()
    (tmp_path / "validation" / "report.py").write_text("")
    assert validate_command.find_suite([tmp_path / "nothing", tmp_path]) == tmp_path
    monkeypatch.chdir(tmp_path)
    assert validate_command.suite_roots()[-1] == tmp_path


def installed_copy(tmp_path) -> Path:
    """A copy of the ddbsc package alone in a site folder, as a wheel installs it."""
    import shutil

    site = tmp_path / "site"
    package = Path(cli.__file__).resolve().parents[1]
    shutil.copytree(package, site / "ddbsc", ignore=shutil.ignore_patterns("__pycache__"))
    return site


def run_installed(site: Path, cwd: Path, *argv: str) -> subprocess.CompletedProcess:
    code = f"import sys; sys.path.insert(0, {str(site)!r}); from ddbsc.cli import main; "
    code += f"sys.exit(main({list(argv)!r}))"
    return subprocess.run(
        [sys.executable, "-c", code], cwd=cwd, capture_output=True, text=True, timeout=120
    )


def test_validate_of_an_installed_ddbsc(tmp_path):
    """Installed without a checkout: one error line, exit 2; in a checkout's folder: runs."""
    site = installed_copy(tmp_path)
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    result = run_installed(site, elsewhere, "validate", "-o", "out")
    assert result.returncode == 2, result.stderr
    assert result.stderr.startswith("ddbsc: error: the validation suite")
    assert len(result.stderr.strip().splitlines()) == 1 and str(site) in result.stderr
    checkout = tmp_path / "checkout"
    (checkout / "validation").mkdir(parents=True)
    (checkout / "validation" / "__init__.py").write_text("")
    (checkout / "validation" / "report.py").write_text(
        "import ddbsc\n"
        "def main(outdir, quick=False):\n"
        "    return f'{outdir}/report.md quick={quick} ddbsc from {ddbsc.__file__}'\n"
    )
    result = run_installed(site, checkout, "validate", "-o", "out", "--quick")
    assert result.returncode == 0, result.stderr
    assert result.stdout == f"wrote out/report.md quick=True ddbsc from {site}/ddbsc/__init__.py\n"


def test_validate_refuses_a_validation_package_from_elsewhere(capsys, monkeypatch, tmp_path):
    """A ``validation`` package that is not the checkout's is not run."""
    other = types.ModuleType("validation.report")
    other.__file__ = str(tmp_path / "site-packages" / "validation" / "report.py")
    other.main = lambda *args, **kwargs: pytest.fail("ran another validation package")
    monkeypatch.setitem(sys.modules, "validation.report", other)
    code, _, err = run(capsys, "validate", "-o", str(tmp_path))
    assert code == 2 and "cannot import the validation suite" in err and "site-packages" in err


def test_validate_calls_the_report(capsys, monkeypatch, tmp_path):
    calls = []
    fake = types.ModuleType("validation.report")
    fake.__spec__ = importlib.machinery.ModuleSpec("validation.report", None)
    fake.main = calls.append
    monkeypatch.setitem(sys.modules, "validation.report", fake)
    code, _, _ = run(capsys, "validate", "-o", str(tmp_path))
    assert code == 0 and calls == [str(tmp_path)]
    fake.main = lambda outdir, quick=False: calls.append((outdir, quick))
    code, _, _ = run(capsys, "validate", "-o", str(tmp_path), "--quick")
    assert code == 0 and calls[-1] == (str(tmp_path), True)


def test_validate_exits_1_when_a_claim_fails(capsys, monkeypatch, tmp_path):
    """The report is written either way; a failing claim is named, and the exit code is 1."""
    from validation.report import Outcome

    fake = types.ModuleType("validation.report")
    fake.__spec__ = importlib.machinery.ModuleSpec("validation.report", None)
    fake.main = lambda *a, **k: pytest.fail("validate() is preferred to main()")
    outcomes = iter(
        [
            Outcome(tmp_path / "report.md", ("12.3", "15.5")),
            Outcome(tmp_path, ()),
            Outcome(tmp_path, (), slow=("15.6",)),
        ]
    )
    fake.validate = lambda outdir, quick=False: next(outcomes)
    monkeypatch.setitem(sys.modules, "validation.report", fake)
    code, out, err = run(capsys, "validate", "-o", str(tmp_path))
    assert code == 1 and out == f"wrote {tmp_path / 'report.md'}\n"
    assert err.startswith("ddbsc: error: 2 claims of the report fail (12.3, 15.5)")
    assert len(err.strip().splitlines()) == 1
    code, _, err = run(capsys, "validate", "-o", str(tmp_path))
    assert code == 0 and err == ""
    code, _, err = run(capsys, "validate", "-o", str(tmp_path))  # a timing: a warning only
    assert code == 0 and err.startswith("ddbsc: warning: timing claim 15.6 of the report fails")


def test_render_of_a_missing_folder_exits_2(capsys, tmp_path):
    code, _, err = run(capsys, "render", str(tmp_path / "nothing"))
    assert code == 2 and "no such folder" in err


def test_output_folder_that_cannot_be_created_exits_2(capsys, tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    for target in (blocker, blocker / "out"):
        code, _, err = run(capsys, "run", str(scene_file(tmp_path, GOOD)), "-o", str(target))
        assert code == 2 and "cannot create the output folder" in err and "Traceback" not in err


def test_progress_bar_on_a_terminal_and_in_a_log(caplog):
    import io
    import logging

    from ddbsc.scenes.runner import Progress

    class Terminal(io.StringIO):
        def isatty(self):
            return True

    tty, log = Terminal(), io.StringIO()
    with caplog.at_level(logging.INFO, logger="ddbsc"):
        for stream in (tty, log):
            bar = Progress(100, "x: ", stream=stream, enabled=None)
            for k in range(1, 101):
                bar.update(k, 0.01 * k)
    assert "x:" in tty.getvalue() and "100/100" in tty.getvalue()  # tqdm's bar
    assert "t = 1 s" in tty.getvalue() and tty.getvalue().endswith("\n")
    assert log.getvalue() == ""  # not a terminal: no bar, one log line per quarter
    lines = [r.getMessage() for r in caplog.records]
    assert len(lines) == 4 and lines[-1].startswith("x: 100/100 steps")
    asked = io.StringIO()
    bar = Progress(10, "y: ", stream=asked, enabled=True)  # asked for: a bar anyway
    for k in range(1, 11):
        bar.update(k, 0.1 * k)
    assert "10/10" in asked.getvalue()


def test_run_scene_from_python_prints_nothing(capsys, tmp_path):
    from ddbsc.scenes import load_scene, run_scene

    run_scene(load_scene(scene_file(tmp_path, GOOD)), tmp_path / "out")
    assert capsys.readouterr() == ("", "")


def test_version_and_log_levels(capsys, tmp_path):
    import ddbsc

    code, out, _ = run(capsys, "--version")
    assert code == 0 and out == f"ddbsc {ddbsc.__version__}\n"
    scene = str(scene_file(tmp_path, GOOD))
    for argv in (["-q", "run"], ["run", "-q"], ["--log-level", "error", "run"]):
        code, out, err = run(capsys, *argv, scene, "-o", str(tmp_path / "q"))
        assert code == 0 and err == "", argv
    code, _, err = run(capsys, "run", scene, "-o", str(tmp_path / "v"), "-vv")
    assert "ddbsc: info: scene: 4 steps of dt = 0.01 (implicit, grid gauss:" in err
    code, _, err = run(capsys, "run", scene, "--log-level", "loud")
    assert code == 2 and "invalid choice" in err


def test_unknown_argument_under_the_command_usage(capsys):
    code, _, err = run(capsys, "run", "experiment-1", "--gird", "85,21")
    assert code == 2
    assert "usage: ddbsc run" in err and "ddbsc run: error: unrecognized arguments: --gird" in err


def test_real_sigint_leaves_a_valid_collection(tmp_path):
    import signal
    import subprocess
    import time

    out_dir = tmp_path / "out"
    # 3000 steps: still running when the signal comes after three frames, however slow the
    # machine running the test is
    cmd = [sys.executable, "-m", "ddbsc", "run", "hair", "-o", str(out_dir), "--every", "1"]
    cmd += ["--steps", "3000"]
    # A suite run in a background job without job control inherits an ignored SIGINT, which
    # Python (and ddbsc) then leave ignored: give the child the default handling.
    proc = subprocess.Popen(
        cmd,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    deadline = time.monotonic() + 120  # guards against a hang only
    pvd = out_dir / "region.pvd"
    while not (pvd.is_file() and len(read_pvd(pvd)) >= 3):
        assert proc.poll() is None and time.monotonic() < deadline, proc.communicate()
        time.sleep(0.05)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "interrupted:" in err and "Traceback" not in err
    counts = {len(read_pvd(out_dir / f"{series}.pvd")) for series in SERIES}
    assert len(counts) == 1 and counts.pop() >= 3
    for series in SERIES:
        for _, name in read_pvd(out_dir / f"{series}.pvd"):
            assert (out_dir / name).is_file()
    assert not list(out_dir.glob(".*.tmp"))
    assert json.loads((out_dir / "summary.json").read_text())["status"] == "interrupted"


def test_a_number_list_after_its_option_is_joined_to_it():
    """``--view -1,4,-2,2``: argparse would take the value for an option; ``--`` and other
    options' values are left as they are."""
    from ddbsc.cli import _joined

    assert _joined(["render", "d", "--view", "-1,4,-2,2"]) == ["render", "d", "--view=-1,4,-2,2"]
    assert _joined(["render", "d", "--view", "-inf,0,0,1"])[-1] == "--view=-inf,0,0,1"
    for argv in (
        ["render", "--", "--view", "-1,2,3,4"],
        ["render", "d", "--view", "--quiet"],
        ["render", "d", "--view"],
        ["run", "s", "--set", "title=--view", "-1"],
    ):
        assert _joined(argv) == argv


def test_an_interrupt_swallowed_by_library_code_is_raised_again():
    """C code that clears the error it sees (during an import) can drop the interrupt the
    handler raised; the command raises it again once the engine's libraries are loaded."""
    import os
    import signal

    with cli._signals() as signals:
        try:
            os.kill(os.getpid(), signal.SIGINT)
        except KeyboardInterrupt:
            pass  # what a library that swallows errors does
        os.kill(os.getpid(), signal.SIGINT)  # a second signal is dropped, as documented
        with pytest.raises(KeyboardInterrupt):
            signals.check()
        signals.check()  # raised once only
