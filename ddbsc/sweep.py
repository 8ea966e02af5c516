"""Parameter sweeps on Dask: every combination of the swept values is one task.

:func:`sweep` with ``{"material.alpha": [10, 20, 40], "material.beta": [1, 2]}`` (what
``ddbsc sweep SCENE --set material.alpha=10,20,40 --set material.beta=1,2 -o DIR`` passes,
see :func:`parse_sets`; the command is :mod:`ddbsc.cli.sweep`) builds the 6 combinations as
scene-loader overrides, submits one task per variant to a ``dask.distributed`` client (a
``LocalCluster`` of two single-threaded worker processes by default, or a running
scheduler), and gathers the results as they complete. Each task runs the scene into
``DIR/<label>/`` with the ordinary runner and returns a small summary; a variant that fails
(bad value, simulation failure, lost worker) is reported with its parameters and the others
are kept.

Output (``DIR``)::

    <label>/            one ``ddbsc run`` folder per variant (frames, summary.json)
    sweep.json          the index (also read by ``ddbsc render DIR``)
    sweep.csv           the comparison table, one row per variant
    sweep.md            the same table in Markdown
    sweep.png           the final frame of every variant, side by side

Needs the ``sweep`` extra (``pip install "ddbsc[sweep]"``).
"""

from __future__ import annotations

import csv
import io
import itertools
import math
import re
import time
import tomllib
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from . import limits
from .errors import DDBSCError, SceneError
from .output.folder import FolderLock, safe_component
from .output.layout import SUMMARY, SWEEP, run_label

#: Columns of the comparison table after the swept parameters.
COLUMNS = (
    "status",
    "steps_done",
    "time",
    "kinetic",
    "potential",
    "dissipated",
    "work",
    "total",
    "max_displacement",
    "radius_min",
    "radius_max",
    "wall_s",
    "error",
)


# -- variants -------------------------------------------------------------------------------
#: The start of a grid spelling with two counts (``gauss:6,4``): its comma does not split.
_GRID_HEAD = re.compile(r"\s*(gauss|uniform|aligned)\s*:\s*[0-9]+\s*")


def _split_values(text: str) -> list[str]:
    """Split ``"1,2,[3,4]"`` at the commas outside brackets and quotes.

    The comma of a grid spelling (``gauss:6,4``, ``aligned:8,21``) does not split.
    """
    parts, depth, quote, start = [], 0, "", 0
    for i, ch in enumerate(text):
        if quote:
            quote = "" if ch == quote else quote
        elif ch in "\"'":
            quote = ch
        elif ch in "[{":
            depth += 1
        elif ch in "]}":
            depth -= 1
        elif ch == "," and depth == 0 and not _GRID_HEAD.fullmatch(text[start:i]):
            parts.append(text[start:i])
            start = i + 1
    parts.append(text[start:])
    return [p.strip() for p in parts]


def _value(text: str):
    """A TOML value (``10``, ``2.5``, ``[1, 2]``, ``"implicit"``), else the bare string."""
    try:
        return tomllib.loads(f"x = {text}")["x"]
    except tomllib.TOMLDecodeError:
        return text


def parse_sets(items: list[str], single: bool = False) -> dict[str, list]:
    """``["material.alpha=10,20", "simulation.dt=0.01"]`` -> ``{key: [values]}``.

    Parameters
    ----------
    items : list of str
        ``KEY=VALUE[,VALUE...]``; each value is a TOML value (``10``, ``[1, 2]``,
        ``"implicit"``) or else a bare string (``implicit``, ``gauss:6,4``).
    single : bool
        Each item has one value (``ddbsc run --set``): the text after ``=`` is not split
        at commas (``simulation.grid=85,21`` is one grid).

    Raises
    ------
    SceneError
        If an item is not ``key=value[,value...]`` or a key repeats.
    """
    out: dict[str, list] = {}
    for item in items:
        key, sep, rest = item.partition("=")
        key = key.strip()
        if not sep or not key or any(not p for p in key.split(".")) or not rest.strip():
            raise SceneError(f"--set {item!r}: expected KEY=VALUE[,VALUE...], e.g. alpha=10,20")
        if key in out:
            raise SceneError(f"--set {key}: given twice")
        values = [rest.strip()] if single else _split_values(rest)
        if any(v == "" for v in values):
            raise SceneError(f"--set {item!r}: empty value")
        out[key] = [_value(v) for v in values]
    return out


def variants(sets: dict[str, list]) -> list[tuple[str, dict]]:
    """Every combination of the swept values as ``(label, {key: value})``, in order.

    Labels name each key by its last part (``alpha=10,beta=2``), by its full path when two
    keys share a last part; they are safe folder names and unique. See
    :func:`iter_variants` for the same one at a time.
    """
    return list(iter_variants(sets))


def count_variants(sets: dict[str, list]) -> int:
    """The number of variants of ``sets`` (without building them)."""
    return math.prod(len(v) for v in sets.values())


def iter_variants(sets: dict[str, list]) -> Iterator[tuple[str, dict]]:
    """The variants of :func:`variants`, built one at a time as they are asked for."""
    keys = list(sets)
    last = [k.split(".")[-1] for k in keys]
    names = [k if last.count(s) > 1 else s for k, s in zip(keys, last, strict=True)]
    seen = set()
    for combo in itertools.product(*(sets[k] for k in keys)):
        text = run_label(zip(names, combo, strict=True)) or "base"
        label = safe_component(text, "base")
        base, i = label, 1
        while label in seen:  # values that differ only in unsafe characters
            i += 1
            label = f"{base}~{i}"
        seen.add(label)
        yield label, dict(zip(keys, combo, strict=True))


def check_sweep(source: str, sets: dict[str, list], base: dict | None = None) -> int:
    """Check a sweep before anything runs; return its number of variants.

    The number of variants and their output must be within :mod:`ddbsc.limits`; the scene
    must load as it is, and each key with at least one of its values (the other keys as in
    the scene): a misspelt key path, or a key none of whose values can work, would fail
    every variant, so it is refused before a cluster starts. A value that fails on its own
    only fails its variants (they are reported, the others run).

    Raises
    ------
    SceneError
        Naming the scene and the key path that cannot be set.
    LimitError
        Too many variants, or too much output in all.
    """
    from .scenes import load_scene

    n = count_variants(sets)
    limits.check(
        limits.VARIANTS, n, "sweep: the --set values make {value} variants", "sweep fewer values"
    )
    scene = load_scene(source, base)
    if scene.is_sweep:
        raise SceneError(
            f"{source}: the scene has its own [sweep] table; sweep it with --set instead"
        )
    for key, values in sets.items():
        errors = []
        for value in values:
            try:
                load_scene(source, dict(base or {}) | {key: value})
                break
            except SceneError as err:
                errors.append(err)
        else:
            if len(values) == 1:
                raise errors[0]
            raise SceneError(f"--set {key}: none of its {len(values)} values works: {errors[0]}")
    run = scene.runs[0]
    per_run = limits.run_estimate(run.document, run.steps).output
    limits.check(
        limits.OUTPUT,
        n * per_run,
        f"sweep: {n} variants would write about {{value}}",
        "sweep fewer values",
    )
    return n


# -- one task -------------------------------------------------------------------------------
def _disks(folder: Path, which: int):
    """Centres (n, 2) and radii (n,) of the disks in frame ``which`` of a run folder."""
    import meshio

    from .output.reader import read_collection

    entries = read_collection(folder, "disks")
    mesh = meshio.read(folder / entries[which][1], file_format="vtu")
    radii = np.asarray(mesh.point_data["radius"], dtype=float)  # one vertex per disk
    return mesh.points[:, :2], radii, len(radii)


def _shape_stats(folder: Path) -> dict:
    """Largest disk displacement from the first to the last saved frame; final radii."""
    try:
        c0, _, n0 = _disks(folder, 0)
        c1, r1, n1 = _disks(folder, -1)
    except Exception:  # no frame written, or unreadable: leave the columns empty
        return {}
    if n0 != n1:
        return {}
    return {
        "max_displacement": float(np.max(np.linalg.norm(c1 - c0, axis=-1))),
        "radius_min": float(r1.min()),
        "radius_max": float(r1.max()),
    }


def run_variant(source: str, label: str, values: dict, outdir: str, base: dict | None = None):
    """Run one variant of a scene into ``outdir`` (a Dask task); never raises.

    Returns
    -------
    dict
        ``label``, ``values``, ``dir``, ``status`` (``completed`` or ``failed``), ``error``,
        ``wall_s`` and, when the run got that far, the final energies (sums over the curves),
        ``steps_done``, ``time`` and the shape statistics of :func:`_shape_stats`.
    """
    from .scenes import load_scene, run_scene

    start = time.perf_counter()
    out = Path(outdir)
    record = {"label": label, "values": values, "dir": out.name, "status": "failed", "error": ""}
    summary = None
    try:
        scene = load_scene(source, dict(base or {}) | values)
        if scene.is_sweep:
            raise SceneError(
                f"{source}: the scene has its own [sweep] table; sweep it with --set instead"
            )
        summary = run_scene(scene, out, progress=False)[0]
        record["status"] = summary["status"]
    except Exception as err:  # reported with the variant's parameters, never lost
        record["error"] = (
            str(err) if isinstance(err, DDBSCError) else f"{type(err).__name__}: {err}"
        )
        summary_path = out / SUMMARY
        if summary_path.is_file():  # a failed simulation wrote what it had
            import json

            try:
                summary = json.loads(summary_path.read_text())
            except ValueError:
                summary = None
    if summary:
        final = summary.get("final") or {}
        if "step" in final:
            record["steps_done"] = int(final["step"])
            record["time"] = float(final["time"])
            for key in ("kinetic", "potential", "dissipated", "work", "total"):
                record[key] = float(final[key])
        record |= _shape_stats(out)
    record["wall_s"] = time.perf_counter() - start
    return record


# -- the sweep ------------------------------------------------------------------------------
def dask_client(scheduler: str | None, n_workers: int, processes: bool):
    """A Dask client of the scheduler at ``scheduler``, or of a new ``LocalCluster`` of
    ``n_workers`` single-threaded workers; returns (client, cluster or None).

    Raises
    ------
    DDBSCError
        If dask.distributed is missing or the scheduler cannot be reached.
    """
    try:
        from dask.distributed import Client, LocalCluster
    except ImportError:
        raise DDBSCError('ddbsc sweep needs dask.distributed: pip install "ddbsc[sweep]"') from None
    if scheduler:
        try:
            return Client(scheduler, timeout="10s"), None
        except Exception as err:  # a bad address, no scheduler there, a timeout
            text = " ".join(str(err).split())[:200] or type(err).__name__
            raise DDBSCError(
                f"sweep: cannot connect to the Dask scheduler {scheduler!r} ({text})"
            ) from None
    cluster = LocalCluster(
        n_workers=n_workers,
        threads_per_worker=1,
        processes=processes,
        dashboard_address=":0",
    )
    return Client(cluster), cluster


def sweep(
    source: str,
    sets: dict[str, list],
    outdir: str | Path,
    *,
    scheduler: str | None = None,
    n_workers: int = 2,
    processes: bool = True,
    base: dict | None = None,
    client=None,
    report=None,
    check: bool = True,
) -> list[dict]:
    """Run every combination of ``sets`` as one Dask task; write the comparison files.

    Parameters
    ----------
    source : str
        Scene file or built-in name.
    sets : dict
        Key path -> list of values (see :func:`parse_sets`).
    outdir : path-like
    scheduler : str, optional
        Address of a running Dask scheduler; default a new ``LocalCluster``.
    n_workers, processes
        Of the local cluster (one thread per worker).
    base : dict, optional
        Overrides applied to every variant before its own (e.g. ``simulation.steps``).
    client : dask.distributed.Client, optional
        Use this client (and leave it open).
    report : callable, optional
        Called with each record as it completes.
    check : bool
        Run :func:`check_sweep` first (the command has already).

    Returns
    -------
    list of dict
        One record per variant, in the order of :func:`variants`.

    Raises
    ------
    SceneError, LimitError
        From :func:`check_sweep`, before any variant runs.
    FolderInUseError
        If another process holds ``outdir``.
    DDBSCError
        If dask.distributed is missing or the scheduler cannot be reached.
    """
    outdir = Path(outdir).resolve()
    if check:
        check_sweep(source, sets, base)
    outdir.mkdir(parents=True, exist_ok=True)
    with FolderLock(outdir):
        return _sweep(source, sets, outdir, scheduler, n_workers, processes, base, client, report)


def _sweep(source, sets, outdir, scheduler, n_workers, processes, base, client, report):
    todo: list[tuple[str, dict]] = []
    records: dict[str, dict] = {}
    # the index is rewritten as variants finish, at most as often as it costs (REWRITE_RATIO)
    last = [-math.inf, 0.0]

    def index(final: bool = False) -> None:
        now = time.perf_counter()
        if not final and now - last[0] < max(1.0, 20 * last[1]):
            return
        write_index(source, sets, todo, records, outdir)
        last[:] = [time.perf_counter(), time.perf_counter() - now]

    own = client is None
    cluster = None
    if own:
        client, cluster = dask_client(scheduler, n_workers, processes)
    try:
        from dask.distributed import as_completed

        futures = {}
        for label, values in iter_variants(sets):
            todo.append((label, values))
            future = client.submit(
                run_variant,
                str(source),
                label,
                values,
                str(outdir / label),
                base,
                key=f"ddbsc-sweep-{label}-{time.time_ns()}",
                pure=False,
            )
            futures[future] = (label, values)
        index(final=True)
        for future in as_completed(futures):
            label, values = futures[future]
            try:
                record = future.result()
            except Exception as err:  # the task itself was lost (worker died, cancelled)
                record = {
                    "label": label,
                    "values": values,
                    "dir": label,
                    "status": "failed",
                    "error": f"{type(err).__name__}: {err}",
                }
            records[label] = record
            if report is not None:
                report(record)
            index()
    finally:
        try:
            index(final=True)  # also after Ctrl-C: render reads the variants done so far
        finally:
            if own:
                client.close()
                if cluster is not None:
                    cluster.close()
    ordered = [records[label] for label, _ in todo if label in records]
    write_outputs(source, sets, ordered, outdir)
    return ordered


def write_index(source, sets: dict[str, list], todo, records: dict[str, dict], outdir: Path):
    """Write ``sweep.json`` for the variants so far: finished ones with their record, the
    others ``"pending"`` (``ddbsc render`` leaves out those without output)."""
    from .output.export import write_json

    runs = [
        {
            "label": label,
            "values": values,
            "dir": label,
            "status": records[label]["status"] if label in records else "pending",
        }
        for label, values in todo
    ]
    done = [records[label] for label, _ in todo if label in records]
    write_json(
        outdir / SWEEP,
        {"scene": str(source), "keys": list(sets), "runs": runs, "records": done},
    )


# -- output ---------------------------------------------------------------------------------
def _cell(value) -> str:
    if value is None:
        return ""
    if isinstance(value, float):
        return f"{value:.6g}" if math.isfinite(value) else str(value)
    return str(value)


def table(sets: dict[str, list], records: list[dict]) -> tuple[list[str], list[list[str]]]:
    """Header and rows of the comparison table."""
    header = ["variant", *sets, *COLUMNS]
    rows = []
    for r in records:
        row = [r["label"], *(_cell(r["values"].get(k)) for k in sets)]
        row += [_cell(r.get(c, "")) for c in COLUMNS[:-1]]
        row.append(" ".join(str(r.get("error", "")).split()))
        rows.append(row)
    return header, rows


def write_outputs(source, sets: dict[str, list], records: list[dict], outdir: Path) -> dict:
    """Write ``sweep.json``, ``sweep.csv``, ``sweep.md`` and ``sweep.png``; return paths."""
    from .output.export import write_json, write_text

    header, rows = table(sets, records)
    paths = {"json": outdir / SWEEP, "csv": outdir / "sweep.csv", "md": outdir / "sweep.md"}
    write_json(
        paths["json"],
        {
            "scene": str(source),
            "keys": list(sets),
            "runs": [
                {"label": r["label"], "values": r["values"], "dir": r["dir"], "status": r["status"]}
                for r in records
            ],
            "records": records,
        },
    )
    text = io.StringIO(newline="")
    writer = csv.writer(text)
    writer.writerow(header)
    writer.writerows(rows)
    write_text(paths["csv"], text.getvalue())

    def md(cells):
        return "| " + " | ".join(c.replace("|", "\\|") for c in cells) + " |"

    n_ok = sum(r["status"] == "completed" for r in records)
    lines = [
        f"# Sweep of {source}",
        "",
        f"{len(records)} variants, {n_ok} completed, {len(records) - n_ok} failed. Energies "
        "are the final values summed over the curves; max_displacement is the largest move "
        "of a disk centre from the first to the last saved frame.",
        "",
        md(header),
        md(["---"] * len(header)),
        *(md(row) for row in rows),
        "",
    ]
    if (outdir / "sweep.png").exists():
        (outdir / "sweep.png").unlink()
    picture = final_frames(records, outdir, outdir / "sweep.png")
    if picture is not None:
        paths["png"] = picture
        lines += ["![final frames](sweep.png)", ""]
    write_text(paths["md"], "\n".join(lines))
    return paths


def final_frames(records: list[dict], outdir: Path, path: Path, columns: int = 4):
    """The last saved frame of every variant in a grid of panels (matplotlib), or None."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return None
    from .output.export import atomic_write
    from .output.layout import SERIES
    from .output.reader import read_collection, read_frame
    from .output.render import BACKGROUND, draw_frame

    panels = []
    for r in records:
        folder = outdir / r["dir"]
        try:
            last = {s: read_collection(folder, s)[-1] for s in SERIES}
            frame = {s: read_frame(folder / f) for s, (_, f) in last.items()}
        except Exception:  # no frame written: no panel
            continue
        title = r["label"] + ("" if r["status"] == "completed" else f" ({r['status']})")
        panels.append((title, last["region"][0], frame))
    if not panels:
        return None
    pts = np.concatenate([f[s].points[:, :2] for _, _, f in panels for s in ("region", "disks")])
    (x0, y0), (x1, y1) = pts.min(axis=0), pts.max(axis=0)
    pad = 0.06 * max(x1 - x0, y1 - y0, 1e-12)
    x0, x1, y0, y1 = x0 - pad, x1 + pad, y0 - pad, y1 + pad
    ncol = min(columns, len(panels))
    nrow = -(-len(panels) // ncol)
    aspect = (y1 - y0) / (x1 - x0)
    size = 3.2
    fig, axes = plt.subplots(
        nrow, ncol, figsize=(size * ncol, size * min(aspect, 3) * nrow + 0.3), squeeze=False
    )
    fig.patch.set_facecolor(BACKGROUND)
    for ax in axes.ravel():
        ax.set_facecolor(BACKGROUND)
        ax.axis("off")
    for ax, (title, t, frame) in zip(axes.ravel(), panels, strict=False):
        draw_frame(ax, frame, (x0, x1, y0, y1), scale=0.7)
        ax.set_title(f"{title}\nt = {t:.3f} s", color="white", fontsize=8)
    fig.tight_layout()
    atomic_write(path, lambda tmp: fig.savefig(tmp, facecolor=BACKGROUND, dpi=100, format="png"))
    plt.close(fig)
    return path
