"""``ddbsc sweep``: variants from --set, tasks on a real dask.distributed LocalCluster."""

from __future__ import annotations

import csv
import json

import pytest

pytest.importorskip("dask.distributed")

from dask.distributed import Client, LocalCluster  # noqa: E402

from ddbsc import cli, sweep  # noqa: E402
from ddbsc.errors import SceneError  # noqa: E402

SCENE = """
[scene]
name = "tiny"

[material]
mu = 1
gamma = 1
alpha = 1

[simulation]
dt = 0.01
steps = 4
grid = [21, 5]

[output]
every = 2
grid = [21, 5]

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


@pytest.fixture(scope="module")
def client():
    with (
        LocalCluster(
            n_workers=2, threads_per_worker=1, processes=False, dashboard_address=":0"
        ) as cluster,
        Client(cluster) as c,
    ):
        c.wait_for_workers(2)
        yield c


@pytest.fixture
def scene(tmp_path):
    path = tmp_path / "tiny.toml"
    path.write_text(SCENE)
    return str(path)


def test_parse_sets_and_variants():
    sets = sweep.parse_sets(["material.alpha=10,20,40", "simulation.scheme=implicit,explicit"])
    assert sets == {
        "material.alpha": [10, 20, 40],
        "simulation.scheme": ["implicit", "explicit"],
    }
    assert sweep.parse_sets(["material.beta=[1, 2, 3],2.5"]) == {"material.beta": [[1, 2, 3], 2.5]}
    out = sweep.variants(sets)
    assert len(out) == 6
    assert out[0] == (
        "alpha=10,scheme=implicit",
        {"material.alpha": 10, "simulation.scheme": "implicit"},
    )
    assert len({label for label, _ in out}) == 6
    same_last = sweep.variants({"material.alpha": [1], "curves.0.material.alpha": [2]})
    assert same_last[0][0] == "material.alpha=1,curves.0.material.alpha=2"
    for bad in (["alpha"], ["=1"], ["a..b=1"], ["a=1,,2"], ["a=1", "a=2"]):
        with pytest.raises(SceneError):
            sweep.parse_sets(bad)


def test_sweep_on_two_workers_keeps_the_others_when_one_fails(client, scene, tmp_path):
    assert len(client.scheduler_info()["workers"]) == 2
    out = tmp_path / "out"
    seen = []
    records = sweep.sweep(
        scene,
        {"material.alpha": [1, 2], "material.gamma": [1, -1]},
        out,
        client=client,
        report=seen.append,
    )
    assert [r["label"] for r in records] == [
        "alpha=1,gamma=1",
        "alpha=1,gamma=-1",
        "alpha=2,gamma=1",
        "alpha=2,gamma=-1",
    ]
    assert len(seen) == 4
    by = {r["label"]: r for r in records}
    for label in ("alpha=1,gamma=1", "alpha=2,gamma=1"):
        r = by[label]
        assert r["status"] == "completed", r
        assert r["steps_done"] == 4 and r["time"] == pytest.approx(0.04)
        assert r["max_displacement"] > 0 and r["radius_min"] == pytest.approx(0.05)
        assert (out / label / "summary.json").is_file()
    for label in ("alpha=1,gamma=-1", "alpha=2,gamma=-1"):
        r = by[label]
        assert r["status"] == "failed"
        assert r["values"]["material.gamma"] == -1
        assert "gamma" in r["error"]
    assert by["alpha=2,gamma=1"]["potential"] != by["alpha=1,gamma=1"]["potential"]
    with open(out / "sweep.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert [row["variant"] for row in rows] == [r["label"] for r in records]
    assert rows[1]["status"] == "failed" and "gamma" in rows[1]["error"]
    assert rows[0]["material.alpha"] == "1" and float(rows[0]["kinetic"]) >= 0
    md = (out / "sweep.md").read_text()
    assert "| alpha=2,gamma=-1 | 2 | -1 | failed |" in md
    assert "2 completed, 2 failed" in md
    assert (out / "sweep.png").stat().st_size > 1000
    index = json.loads((out / "sweep.json").read_text())
    assert [r["dir"] for r in index["runs"]] == [r["label"] for r in records]


def test_simulation_failure_is_reported_with_its_parameters(client, scene, tmp_path):
    # a huge time step with the explicit scheme blows up after a few steps
    records = sweep.sweep(
        scene,
        {"simulation.scheme": ["implicit", "explicit"], "simulation.dt": [0.5]},
        tmp_path / "out",
        client=client,
        base={"simulation.steps": 40, "output.every": 1},
    )
    ok, bad = records
    assert ok["status"] == "completed"
    assert bad["status"] == "failed" and bad["error"]
    assert bad["values"] == {"simulation.scheme": "explicit", "simulation.dt": 0.5}


def test_cli_sweep_exit_codes(monkeypatch, capsys, scene, tmp_path):
    real = sweep.dask_client

    def local_threads(scheduler, n_workers, processes):  # keep the test quick
        assert scheduler is None and n_workers == 2
        return real(None, n_workers, False)

    monkeypatch.setattr(sweep, "dask_client", local_threads)
    out = tmp_path / "cli"
    code = cli.main(["sweep", scene, "--set", "material.alpha=1,3", "-o", str(out), "--steps", "2"])
    assert code == 0, capsys.readouterr().err
    assert "2 of 2 variants completed" in capsys.readouterr().out
    code = cli.main(["sweep", scene, "--set", "material.mu=1,-2", "-o", str(out)])
    err = capsys.readouterr().err
    assert code == 1
    assert "failed variant mu=-2 {'material.mu': -2}" in err
    assert cli.main(["sweep", scene, "-o", str(out)]) == 2
    assert cli.main(["sweep", scene, "--set", "alpha"]) == 2
    assert cli.main(["sweep", str(tmp_path / "nope.toml"), "--set", "a=1"]) == 2


def test_default_local_cluster_of_two_worker_processes(scene, tmp_path):
    """The default of ``ddbsc sweep``: two single-threaded worker processes."""
    client, cluster = sweep.dask_client(None, 2, True)
    try:
        client.wait_for_workers(2)
        workers = client.scheduler_info()["workers"].values()
        assert len(workers) == 2 and all(w["nthreads"] == 1 for w in workers)
        records = sweep.sweep(scene, {"material.alpha": [1, 2]}, tmp_path, client=client)
    finally:
        client.close()
        cluster.close()
    assert [r["status"] for r in records] == ["completed", "completed"]


def test_cli_sweep_on_an_existing_scheduler(client, capsys, scene, tmp_path):
    address = client.scheduler.address
    out = tmp_path / "remote"
    argv = ["sweep", scene, "--set", "material.alpha=1,2", "--scheduler", address, "-o", str(out)]
    assert cli.main(argv) == 0, capsys.readouterr().err
    assert f"2 variants on {address}" in capsys.readouterr().err
    assert (out / "alpha=2" / "summary.json").is_file()
    assert len(client.scheduler_info()["workers"]) == 2  # the cluster is left running
