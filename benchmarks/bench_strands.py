"""Batched strands against their speed requirements, and PyElastica beside them (a script).

For 1, 10, 100 and 1000 strands it runs ``ddbsc bench strands --strands N --json`` in a
fresh subprocess each (so that the peak memory is that of one size) and prints steps/s,
the time per step, the real-time factor, the peak RSS and the cost per strand relative to
one strand (constant if the cost grows linearly). PyElastica runs in the subprocesses of
1 and 100 strands when it is installed (``pip install "ddbsc[bench]"``); its figures come
from the same run.

Requirements (the scene is described in :mod:`ddbsc.bench`):

* 100 strands at real time or faster: >= 125 steps/s at dt = 0.008;
* one strand at >= 50x real time: <= 160 us per step;
* cost linear in the number of strands (per-strand cost of 1000 within 2x of that of 10);
* 1000 strands within 1 GB of peak memory.

Run with ``.venv/bin/python benchmarks/bench_strands.py [--sizes 1 10 100 1000] [--quick]``.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys

SIZES = (1, 10, 100, 1000)
COMPARE = (1, 100)  # sizes at which PyElastica runs beside ddbsc


def run_size(n: int, pyelastica: bool, quick: bool) -> dict:
    cmd = [sys.executable, "-m", "ddbsc", "bench", "strands", "--strands", str(n), "--json"]
    if n >= 1000 or quick:
        cmd += ["--repeats", "3", "--warmup", "1"]
    if not pyelastica:
        cmd += ["--pyelastica", "off"]
    out = subprocess.run(cmd, capture_output=True, text=True, check=False)
    if out.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)} failed:\n{out.stderr}")
    return json.loads(out.stdout.strip().splitlines()[-1])


def mark(ok: bool) -> str:
    return "OK" if ok else "MISSED"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=list(SIZES))
    parser.add_argument("--quick", action="store_true", help="fewer repeats")
    parser.add_argument("--no-pyelastica", action="store_true")
    args = parser.parse_args(argv)
    results = {}
    for n in args.sizes:
        results[n] = run_size(n, n in COMPARE and not args.no_pyelastica, args.quick)
        print(f"  measured {n} strands", file=sys.stderr, flush=True)
    first = results[min(results)]
    print(f"scene: N strands {first['scene'].split(' ', 2)[2]}")
    print(f"grid per strand: {first['grid'][0]} x {first['grid'][1]}")
    print()
    head = f"{'strands':>8} {'steps/s':>10} {'per step':>10} {'real time':>10} "
    head += f"{'peak RSS':>9} {'per-strand cost':>16} {'PyElastica RTF':>15}"
    print(head)
    base = first["seconds_per_step"] / first["strands"]
    for n, r in results.items():
        per = r["seconds_per_step"] / n / base
        pe = r.get("pyelastica_real_time_factor")
        print(
            f"{n:>8} {r['steps_per_second']:>10.4g} {1e3 * r['seconds_per_step']:>8.4g}ms "
            f"{r['real_time_factor']:>9.3g}x {r['peak_rss_mb']:>6.0f} MB {per:>15.3g}x "
            f"{(f'{pe:.3g}x' if pe is not None else '-'):>15}"
        )
    print("(per-strand cost: time per step per strand relative to the smallest size)")
    print()
    for n, r in results.items():
        pe = r.get("pyelastica")
        if pe:
            print(
                f"{n} strand{'s' if n != 1 else ''}: ddbsc {r['real_time_factor']:.3g}x real "
                f"time, PyElastica {pe['version']} ({pe['rods']} rod(s) x "
                f"{pe['elements']} elements, PositionVerlet dt = {pe['dt']:.2g}) "
                f"{pe['real_time_factor']:.3g}x real time "
                f"({pe['wall_per_0.008_s_ms']:.3g} ms of wall per 0.008 s simulated)"
            )
    print()
    print("targets:")
    if 100 in results:
        r = results[100]
        print(
            f"  100 strands >= 125 steps/s:       {r['steps_per_second']:.4g} steps/s  "
            f"{mark(r['steps_per_second'] >= 125)}"
        )
    if 1 in results:
        us = 1e6 * results[1]["seconds_per_step"]
        print(f"  1 strand <= 160 us per step:      {us:.4g} us  {mark(us <= 160)}")
    if 10 in results and 1000 in results:
        ratio = (results[1000]["seconds_per_step"] / 1000) / (results[10]["seconds_per_step"] / 10)
        print(
            f"  linear cost (per strand, 1000 vs 10 within 2x): {ratio:.3g}x  "
            f"{mark(0.5 <= ratio <= 2.0)}"
        )
    if 1000 in results:
        mb = results[1000]["peak_rss_mb"]
        print(f"  1000 strands within 1 GB:         {mb:.0f} MB  {mark(mb <= 1024)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
