"""``ddbsc bench strands``: a short run of the benchmark command and its JSON output."""

from __future__ import annotations

import json
import sys

import pytest

from ddbsc import bench, cli
from ddbsc.dynamics.constraints import ConstantRadii, FixDisks


def test_bench_json(capsys):
    argv = ["bench", "strands", "--strands", "2", "--steps", "2", "--repeats", "2"]
    code = cli.main([*argv, "--warmup", "1", "--json", "--pyelastica", "off"])
    out, _ = capsys.readouterr()
    assert code == 0
    result = json.loads(out)
    assert result["strands"] == 2 and result["disks"] == 8 and result["dt"] == 0.008
    assert result["steps_per_second"] > 0 and result["peak_rss_mb"] > 10
    assert result["real_time_factor"] == pytest.approx(0.008 * result["steps_per_second"])
    assert result["steps_per_repeat"] == 2 and result["steps_taken"] == 5
    assert "pyelastica_real_time_factor" not in result


def test_bench_text(capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "elastica", None)  # as if not installed
    code = cli.main(["bench", "strands", "--strands", "1", "--steps", "1", "--repeats", "1"])
    out, _ = capsys.readouterr()
    assert code == 0
    assert "steps/s" in out and "real-time factor" in out and "peak RSS" in out
    assert "PyElastica: not installed" in out


def test_pyelastica_absent_gives_none(monkeypatch):
    monkeypatch.setitem(sys.modules, "elastica", None)
    assert bench.pyelastica_strands(1) is None


def test_scene_is_clamped_strands_under_gravity():
    sim = bench.strands_simulation(3)
    assert sim.n_strands == 3 and sim.dt == 0.008 and sim.scheme == "implicit"
    kinds = {type(c) for c in sim.constraints[0]}
    assert kinds == {FixDisks, ConstantRadii}
    state = sim.step()
    assert state.strands.shape == (3, 24)
    roots = sim.state.strands[:, :6]
    first = sim.run(1)
    assert next(first).strands[:, :6] == pytest.approx(roots)


def test_bad_arguments():
    assert cli.main(["bench", "strands", "--strands", "0"]) == 2
    assert cli.main(["bench", "nothing"]) == 2


def test_bench_rest_initial(capsys):
    argv = ["bench", "strands", "--strands", "2", "--steps", "2", "--repeats", "1"]
    code = cli.main([*argv, "--warmup", "1", "--json", "--pyelastica", "off", "--rest", "initial"])
    out, _ = capsys.readouterr()
    assert code == 0
    result = json.loads(out)
    assert result["rest"] == "initial" and "rest = 'initial'" in result["scene"]
    assert result["newton_iterations_per_step"] >= 0


def test_rest_scene_is_the_pyelastica_rod():
    sim = bench.strands_simulation(3, rest="initial")
    assert sim.rest is not None and len(sim.rest) == 3
    rod = bench.rod_properties()
    assert rod["bending"] == pytest.approx(1e6 * 3.141592653589793 * 1e-8 / 4)
    tips = [c.skeleton(1.0) - c.skeleton(0.0) for c in sim.rest]
    assert all(abs(float((t @ t) ** 0.5) - 1.0) < 1e-12 for t in tips)
    roots = sim.state.strands[:, :6]
    assert next(sim.run(1)).strands[:, :6] == pytest.approx(roots)
