"""Scale: steps/s and memory against the number of strands, PyElastica beside,
and one scene on a two-worker Dask LocalCluster against one process (a script).

1. ``ddbsc bench strands --strands N --json`` in a fresh subprocess for each N (1000,
   10,000 and 100,000 by default; larger batches as simulations of 2048 strands, as a run
   steps them), so that the peak RSS is that of one size: steps/s, time per step, the cost
   per strand (target: at most 35 us at 1000 strands) and the peak memory per strand.
2. PyElastica (``pip install "ddbsc[bench]"``) on the equivalent rods at 1, 100 and 1000
   rods, timed in the same subprocesses where the sizes meet and on its own otherwise; the
   ratio of the real-time factors.
3. ``grass-field`` (10,000 blades, rest shape) for ``--dask-steps`` steps: in one process
   (``run_scene``) and in chunks of 5000 on a LocalCluster of two single-threaded workers
   (:func:`ddbsc.distributed.run_chunks`), the cluster's start-up timed apart; target: within
   1.3x of the one-process time.

It writes ``scale.png`` (steps/s and peak memory against strands) and ``scale.json`` to
``--out`` (default ``results/bench-scale``) and prints the load of the machine (it is
shared: figures vary by tens of percent).

Run with ``.venv/bin/python benchmarks/bench_scale.py [--sizes 1000 10000 100000] [--quick]``.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

SIZES = (1000, 10_000, 100_000)
RODS = (1, 100, 1000)
CHUNK = 2048


def bench(n: int, pyelastica: bool, quick: bool) -> dict:
    cmd = [sys.executable, "-m", "ddbsc", "bench", "strands", "--strands", str(n), "--json"]
    if n > CHUNK:
        cmd += ["--chunk", str(CHUNK)]
    if n >= 10_000 or quick:
        # three untimed steps: the first three of a run are slower (1000 strands, December
        # 2026: 69, 46 and 51 ms, then 30.5 ms a step)
        cmd += ["--repeats", "3", "--warmup", "3", "--steps", "1" if n >= 100_000 else "2"]
    if not pyelastica:
        cmd += ["--pyelastica", "off"]
    env = os.environ | {"DDBSC_MAX_MEMORY_GB": "inf"}
    out = subprocess.run(cmd, capture_output=True, text=True, check=False, env=env)
    if out.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)} failed:\n{out.stderr}")
    return json.loads(out.stdout.strip().splitlines()[-1])


def pyelastica_alone(n: int) -> dict | None:
    code = (
        "import json; from ddbsc.bench import pyelastica_strands; "
        f"print(json.dumps(pyelastica_strands({n}, seconds=3.0)))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    return json.loads(out.stdout.strip().splitlines()[-1]) if out.returncode == 0 else None


def dask_run(steps: int, chunk: int) -> dict:
    """grass-field in one process and in chunks on a two-worker LocalCluster."""
    from dask.distributed import Client, LocalCluster

    from ddbsc.distributed import run_chunks
    from ddbsc.scenes import load_scene, run_scene

    sets = {"simulation.steps": steps, "output.every": steps}
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        scene = load_scene("grass-field", sets)
        summary = run_scene(scene, Path(tmp) / "one")[0]
        one = time.perf_counter() - t0
        t0 = time.perf_counter()
        cluster = LocalCluster(n_workers=2, threads_per_worker=1, dashboard_address=":0")
        client = Client(cluster)
        client.run(lambda: __import__("ddbsc.scenes"))  # the workers import the engine
        start = time.perf_counter() - t0
        try:
            t0 = time.perf_counter()
            chunked = run_chunks(
                load_scene("grass-field", sets, chunk=chunk),
                Path(tmp) / "dask",
                source="grass-field",
                overrides=sets,
                chunk=chunk,
                client=client,
            )
            two = time.perf_counter() - t0
        finally:
            client.close()
            cluster.close()
    assert chunked["status"] == "completed", chunked["message"]
    return {
        "strands": len(scene.runs[0].bodies),
        "steps": steps,
        "one_process_s": one,
        "one_process_steps_s": summary["timings"]["steps_s"],
        "dask_s": two,
        "dask_chunks": len(chunked["chunks"]),
        "dask_chunk_steps_s": chunked["timings"]["chunk_steps_s"],
        "cluster_start_s": start,
        "ratio": two / one,
    }


def plot(results: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = sorted(results)
    fig, (a, b) = plt.subplots(1, 2, figsize=(9, 3.6))
    a.loglog(n, [results[k]["steps_per_second"] for k in n], "o-")
    a.set_xlabel("strands (8 disks)")
    a.set_ylabel("steps/s")
    a.grid(True, which="both", alpha=0.3)
    b.loglog(n, [results[k]["peak_rss_mb"] for k in n], "o-", color="C1")
    b.set_xlabel("strands (8 disks)")
    b.set_ylabel("peak RSS (MB)")
    b.grid(True, which="both", alpha=0.3)
    fig.suptitle("ddbsc: clamped strands under gravity, implicit dt = 0.008")
    fig.tight_layout()
    fig.savefig(path, dpi=100)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=list(SIZES))
    parser.add_argument("--rods", type=int, nargs="+", default=list(RODS))
    parser.add_argument("--quick", action="store_true", help="fewer repeats")
    parser.add_argument("--dask-steps", type=int, default=20, metavar="K")
    parser.add_argument("--dask-chunk", type=int, default=5000, metavar="S")
    parser.add_argument("--no-dask", action="store_true")
    parser.add_argument("--out", default="results/bench-scale")
    args = parser.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    load = os.getloadavg()
    print(
        f"load average before: {load[0]:.2f} {load[1]:.2f} {load[2]:.2f} on {os.cpu_count()} cores"
    )
    results, rods = {}, {}
    for n in sorted(set(args.sizes)):
        results[n] = bench(n, n in args.rods, args.quick)
        if results[n].get("pyelastica"):
            rods[n] = results[n]["pyelastica"]
        print(f"  measured {n} strands", file=sys.stderr, flush=True)
    for n in args.rods:
        if n not in rods:
            pe = pyelastica_alone(n)
            if pe is not None:
                rods[n] = pe
            if n not in results:  # ddbsc at the same size, for the ratio
                results[n] = bench(n, False, args.quick)
    print()
    print(f"{'strands':>8} {'chunks':>6} {'steps/s':>9} {'per step':>10} {'per strand':>11} "
          f"{'peak RSS':>9} {'RSS/strand':>11} {'setup':>8}")  # fmt: skip
    for n in sorted(results):
        r = results[n]
        per = 1e6 * r["seconds_per_step"] / n
        print(
            f"{n:>8} {r['chunks']:>6} {r['steps_per_second']:>9.4g} "
            f"{1e3 * r['seconds_per_step']:>8.4g}ms {per:>9.3g}us {r['peak_rss_mb']:>6.0f} MB "
            f"{1e3 * r['peak_rss_mb'] / n:>8.3g} KB {r['setup_s']:>7.1f}s"
        )
    if 1000 in results:
        per = 1e6 * results[1000]["seconds_per_step"] / 1000
        print(f"target: 1000 strands at most 35 us a strand and step: {per:.3g} us "
              f"{'OK' if per <= 35 else 'MISSED'}")  # fmt: skip
    if rods:
        print()
        print(f"{'rods':>6} {'ddbsc RTF':>10} {'PyElastica RTF':>15} {'ratio':>8}")
        for n in sorted(rods):
            d = results[n]["real_time_factor"]
            pe = rods[n]["real_time_factor"]
            print(f"{n:>6} {d:>9.3g}x {pe:>14.3g}x {d / pe:>8.3g}")
        pe = next(iter(rods.values()))
        print(
            f"(PyElastica {pe['version']}: Cosserat rods of {pe['elements']} elements, "
            f"PositionVerlet dt = {pe['dt']:.2g}; RTF = simulated seconds per wall second)"
        )
    dask = None
    if not args.no_dask:
        dask = dask_run(args.dask_steps, args.dask_chunk)
        print()
        print(
            f"grass-field, {dask['strands']} blades, {dask['steps']} steps: one process "
            f"{dask['one_process_s']:.1f} s (stepping {dask['one_process_steps_s']:.1f} s); "
            f"{dask['dask_chunks']} chunks on a two-worker LocalCluster {dask['dask_s']:.1f} s "
            f"(stepping {', '.join(f'{x:.1f}' for x in dask['dask_chunk_steps_s'])} s; cluster "
            f"start {dask['cluster_start_s']:.1f} s apart): ratio {dask['ratio']:.2f} "
            f"{'OK' if dask['ratio'] <= 1.3 else 'MISSED'} (target 1.3)"
        )
    load = os.getloadavg()
    print(f"load average after: {load[0]:.2f} {load[1]:.2f} {load[2]:.2f}")
    plot(results, out / "scale.png")
    (out / "scale.json").write_text(
        json.dumps({"sizes": results, "pyelastica": rods, "dask": dask}, indent=1)
    )
    print(f"wrote {out / 'scale.png'} and {out / 'scale.json'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
