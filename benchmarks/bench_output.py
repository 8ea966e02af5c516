"""What writing the output costs a run (a script, not a test): the 7-strand hair scene.

Runs the built-in ``hair`` scene (``--steps`` steps, a frame every ``--every``) ``--repeats``
times in turn

- without output (the simulations stepped alone), also with one numba thread fewer (as
  the stepping has while a writer process runs: a fair baseline for it),
- with output written by the writer process (``writer="background"``, the default where it
  can be started),
- with output written in the stepping process (``writer="inline"``),

and prints medians over the repeats of the time of a step, of a frame in the stepping loop
(hand-off to the writer, or the whole writing inline), of the writer process's own work per
frame, and of the wall time of the run. The requirement: a frame costs the stepping
loop at most a quarter of a step.

Run with ``.venv/bin/python benchmarks/bench_output.py [--steps N] [--every K] [--repeats R]``.
"""

from __future__ import annotations

import argparse
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np

from ddbsc.scenes import load_scene, run_scene

TARGET = 0.25  # a frame's cost in the stepping loop, in steps


def stepping_alone(scene, spare: bool = False) -> tuple[float, float]:
    """(median step, wall of setup and loop) of the scene's simulations, no output; with
    ``spare``, on one numba thread fewer (what the runner leaves a writer process)."""
    import numba

    threads = numba.get_num_threads()
    if spare and threads > 1:
        numba.set_num_threads(threads - 1)
    try:
        return _stepping(scene)
    finally:
        numba.set_num_threads(threads)


def _stepping(scene) -> tuple[float, float]:
    start = time.perf_counter()
    sims = [sim for sim, _ in scene.runs[0].batches()]
    steps = []
    for _ in range(scene.runs[0].steps):
        t0 = time.perf_counter()
        for sim in sims:
            sim.step()
        steps.append(time.perf_counter() - t0)
    return float(np.median(steps)), time.perf_counter() - start


def with_output(scene, folder: Path, writer: str) -> dict:
    (summary,) = run_scene(scene, folder, progress=False, writer=writer)
    t = summary["timings"]
    frames = summary["frames"]["count"]
    return {
        "step": t["steps_s"] / t["steps_done"],
        "frame": t["frame_writing_median_s"],
        "handoff": (t["writing_s"] - t["writer_wait_s"]) / frames,
        "wait": t["writer_wait_s"] / frames,
        "busy": t["writer_busy_s"] / frames,
        "wall": t["wall_s"],
        "frames": frames,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=600)
    parser.add_argument("--every", type=int, default=3, help="the scene's own is 3")
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    scene = load_scene("hair", {"simulation.steps": args.steps, "output.every": args.every})
    root = Path(tempfile.mkdtemp(prefix="bench_output_"))
    rows = {"alone": [], "spare": [], "background": [], "inline": []}
    try:
        with_output(scene, root / "warm", "background")  # compile and load the kernels once
        for k in range(args.repeats):
            rows["alone"].append(stepping_alone(scene))
            rows["spare"].append(stepping_alone(scene, spare=True))
            for writer in ("background", "inline"):
                rows[writer].append(with_output(scene, root / f"{writer}{k}", writer))
                shutil.rmtree(root / f"{writer}{k}")
    finally:
        shutil.rmtree(root, ignore_errors=True)

    def med(name, key):
        return float(np.median([r[key] for r in rows[name]]))

    step = float(np.median([r[0] for r in rows["alone"]]))
    wall = float(np.median([r[1] for r in rows["alone"]]))
    frames = rows["background"][0]["frames"]
    print(
        f"hair: 7 strands, {args.steps} steps, a frame every {args.every} ({frames} frames), "
        f"medians of {args.repeats} runs"
    )
    print(f"  no output      step {1e3 * step:7.3f} ms, wall {wall:6.2f} s")
    spare = [float(np.median([r[i] for r in rows["spare"]])) for i in (0, 1)]
    print(
        f"  no output, a numba thread fewer: step {1e3 * spare[0]:7.3f} ms, wall {spare[1]:6.2f} s"
        " (the baseline of the writer process)"
    )
    ratios = {}
    for name in ("background", "inline"):
        # the frame against the steps of the same run: both under the same load
        ratio = float(np.median([r["frame"] / r["step"] for r in rows[name]]))
        ratios[name] = ratio
        base = spare[1] if name == "background" else wall
        extra = (med(name, "wall") - base) / frames
        print(
            f"  {name:10s}     step {1e3 * med(name, 'step'):7.3f} ms, "
            f"wall {med(name, 'wall'):6.2f} s ({1e3 * extra:+.2f} ms a frame); "
            f"a frame costs the loop {1e3 * med(name, 'frame'):.3f} ms = {ratio:.3f} steps, "
            f"the writer {1e3 * med(name, 'busy'):.3f} ms"
        )
        if name == "background":
            handoff = float(np.median([r["handoff"] / r["step"] for r in rows[name]]))
            print(
                f"  {'':10s}     of which handing the frame over {1e3 * med(name, 'handoff'):.3f}"
                f" ms = {handoff:.3f} steps, waiting for the writer to catch up "
                f"{1e3 * med(name, 'wait'):.3f} ms"
            )
    ok = ratios["background"] <= TARGET
    print(f"  target (a frame <= {TARGET} step, writer process): {'met' if ok else 'NOT met'}")


if __name__ == "__main__":
    main()
