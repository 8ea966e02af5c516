"""Load scene files: TOML -> validated document -> curves, materials and simulation settings.

Loading checks everything a file can get wrong (syntax, unknown keys, types, values, curves
that cannot exist) and raises one :class:`~ddbsc.SceneError` whose message names the file and
the key path. The engine objects (forces, constraints, :class:`Simulation`) are built by
:meth:`Run.simulations`, fresh for each run.
"""

from __future__ import annotations

import copy
import dataclasses
import json
import math
import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .. import limits
from ..errors import DDBSCError, SceneError
from ..geometry.curve import DiskBSpline
from ..material import Material
from ..output.layout import run_label
from .gridspec import GridSpec, parse_grid
from .schema import SCENE, SchemaError, join, quote, validate

BUILTIN_DIR = Path(__file__).resolve().parent
DEFAULT_STEPS = 100
MAX_STEPS = 10**7
#: Most strands one simulation of a run steps (:meth:`Run.batches`): bigger batches gain
#: nothing per strand (measured: the cost per strand of 4,000 equals that of 1,000 within
#: the noise), their temporaries only take more memory.
CHUNK = 2048


# -- finding scenes -------------------------------------------------------------------------
def builtin_scenes() -> dict[str, str]:
    """Built-in scene names and their one-line descriptions, sorted by name."""
    out = {}
    for path in sorted(BUILTIN_DIR.glob("*.toml")):
        with path.open("rb") as fh:
            doc = tomllib.load(fh)
        out[path.stem] = doc.get("scene", {}).get("description", "")
    return out


def scene_path(source: str | Path) -> Path:
    """The file of a scene given as a path or a built-in name.

    Raises
    ------
    SceneError
        If it is neither an existing file nor a built-in scene.
    """
    path = Path(source)
    if path.is_file():
        return path
    builtin = BUILTIN_DIR / f"{source}.toml"
    if not str(source).endswith(".toml") and builtin.is_file():
        return builtin
    names = ", ".join(builtin_scenes())
    raise SceneError(f"{source}: no such scene file, and no built-in scene of that name ({names})")


# -- the loaded scene -----------------------------------------------------------------------
@dataclass
class Body:
    """One curve of a run with its material, constraint and force specifications."""

    name: str
    curve: DiskBSpline
    material: Material
    constraints: list[dict]
    forces: list[dict]
    path: str
    material_spec: dict = field(default_factory=dict)

    def batch_key(self) -> tuple:
        """Bodies with equal keys can be stepped as one batch of strands."""
        return (
            self.curve.degree,
            tuple(self.curve.knots.tolist()),
            json.dumps(self.material_spec, sort_keys=True),
        )


@dataclass
class Run:
    """One simulation of a scene (a sweep has several)."""

    label: str
    values: dict
    document: dict
    bodies: list[Body]
    dt: float
    steps: int
    every: int
    scheme: str
    inertia: str
    mass: str
    grid: GridSpec
    export_grid: tuple[int, int] | None
    source: str = ""
    rho_inf: float = 0.8
    rest: str | None = None
    tolerance: float | None = None
    monitor: bool = True
    grid_tolerance: float = 1e-6
    #: Grids given for batch groups (by :meth:`Body.batch_key`): a chunk of a distributed
    #: run is assembled on the grid of its whole group (:meth:`subset`).
    fixed_grids: dict = field(default_factory=dict)

    def simulations(self) -> list:
        """Fresh :class:`ddbsc.dynamics.simulation.Simulation` objects, one per body.

        Raises
        ------
        SceneError
            If the engine rejects a constraint or force of the scene.
        """
        return [self._simulation([i]) for i in range(len(self.bodies))]

    def batches(self, chunk: int | None = None) -> list[tuple[object, list[int]]]:
        """Fresh simulations that step bodies sharing knots, degree and material together.

        Parameters
        ----------
        chunk : int, optional
            Most bodies one simulation steps (default :data:`CHUNK`): a larger group is
            split into simulations of consecutive bodies, all on the grid of the whole
            group, so that the temporaries of a step are bounded while the numbers stay
            those of one batch (every strand's arithmetic is its own).

        Returns
        -------
        list of (Simulation, list of int)
            Each simulation and the indices of the bodies it holds, in strand order; every
            body is in exactly one.
        """
        from .build import build_grid

        chunk = CHUNK if chunk is None else max(1, int(chunk))
        out = []
        for members in self.groups():
            grid = self.fixed_grids.get(self.bodies[members[0]].batch_key())
            if grid is None and len(members) > chunk:  # the most demanding strand's rule
                try:
                    grid = build_grid(
                        self.grid,
                        [self.bodies[i].curve for i in members],
                        self.bodies[members[0]].material,
                        self.grid_tolerance,
                    )
                except (DDBSCError, ValueError) as err:
                    raise SceneError(f"{self.source}: curves: {err}") from None
            for lo in range(0, len(members), chunk):
                part = members[lo : lo + chunk]
                out.append((self._simulation(part, grid), part))
        return out

    def groups(self) -> list[list[int]]:
        """Indices of the bodies that can be stepped as one batch (:meth:`Body.batch_key`),
        in order of their first body."""
        groups: dict[tuple, list[int]] = {}
        for i, body in enumerate(self.bodies):
            groups.setdefault(body.batch_key(), []).append(i)
        return list(groups.values())

    def subset(self, members: list[int], grids: dict | None = None) -> Run:
        """This run restricted to the bodies ``members`` (a chunk of a distributed run).

        ``grids`` maps the index of a group's first body to that group's grid, so that a
        chunk is assembled exactly as in the whole run (:meth:`grids`).
        """
        return dataclasses.replace(
            self, bodies=[self.bodies[i] for i in members], fixed_grids=dict(grids or {})
        )

    def grids(self) -> dict:
        """The grid of every batch group of more than one body, keyed by the group's
        :meth:`Body.batch_key` (what :meth:`subset` needs to assemble a chunk like the whole
        run)."""
        from .build import build_grid

        out = {}
        for members in self.groups():
            if len(members) > 1:
                curves = [self.bodies[i].curve for i in members]
                first = self.bodies[members[0]]
                out[first.batch_key()] = build_grid(
                    self.grid, curves, first.material, self.grid_tolerance
                )
        return out

    def _simulation(self, members: list[int], grid=None):
        from ..dynamics.simulation import Simulation
        from .build import build_constraint, build_force, build_grid

        bodies = [self.bodies[i] for i in members]
        if grid is None:
            grid = self.fixed_grids.get(bodies[0].batch_key())
        try:
            per_body = []
            for body in bodies:
                constraints = [build_constraint(c, body) for c in body.constraints]
                forces = [build_force(f, body) for f in body.forces]
                per_body.append((constraints, forces))
            shared = all(
                b.constraints == bodies[0].constraints and b.forces == bodies[0].forces
                for b in bodies
            )
            if shared:  # one flat list applies to every strand (and is evaluated once)
                constraints, forces = per_body[0]
            else:
                constraints = [c for c, _ in per_body]
                forces = [f for _, f in per_body]
            curves = bodies[0].curve if len(bodies) == 1 else [b.curve for b in bodies]
            return Simulation(
                curves,
                bodies[0].material,
                constraints=constraints,
                forces=forces,
                scheme=self.scheme,
                rho_inf=self.rho_inf,
                rest=self.rest,
                dt=self.dt,
                tolerance=self.tolerance,
                monitor=self.monitor,
                inertia=self.inertia,
                mass=self.mass,
                grid=(
                    build_grid(self.grid, curves, bodies[0].material, self.grid_tolerance)
                    if grid is None
                    else grid
                ),
            )
        except SceneError:
            raise
        except (DDBSCError, ValueError, RuntimeError, ArithmeticError) as err:
            # RuntimeError: e.g. a singular mass matrix from a zero density
            where = bodies[0].path if len(bodies) == 1 else "curves"
            raise SceneError(f"{self.source}: {where}: {err}") from None


@dataclass
class Scene:
    """A loaded scene: its runs (one, or one per sweep value) and where it came from."""

    name: str
    description: str
    source: Path
    runs: list[Run]
    sweep: dict = field(default_factory=dict)

    @property
    def is_sweep(self) -> bool:
        return bool(self.sweep)


# -- loading --------------------------------------------------------------------------------
def load_scene(
    source: str | Path, overrides: dict | None = None, chunk: int | None = None
) -> Scene:
    """Load, validate and build a scene.

    Parameters
    ----------
    source : str or Path
        A scene file or the name of a built-in scene (see :func:`builtin_scenes`).
    overrides : dict, optional
        Key paths and values applied before validation, e.g. ``{"simulation.dt": 0.01,
        "simulation.steps": 5, "output.every": 1}``. Setting ``simulation.steps`` drops
        ``simulation.duration``.
    chunk : int, optional
        The run steps at most this many curves in one process (a run on a Dask cluster in
        chunks, :mod:`ddbsc.distributed`): the memory limit applies to one chunk.

    Returns
    -------
    Scene

    Raises
    ------
    SceneError
        With the file name and the key path of the first problem.
    """
    path = scene_path(source)
    label = str(path) if path.parent != BUILTIN_DIR else path.name
    try:
        limits.check(
            limits.SCENE_SIZE,
            path.stat().st_size,
            f"{label}: the scene file has {{value}}",
            "split it",
        )
        with path.open("rb") as fh:
            raw = tomllib.load(fh)
    except UnicodeDecodeError:
        raise SceneError(f"{label}: invalid TOML: the file is not UTF-8 text") from None
    except (tomllib.TOMLDecodeError, ValueError, RecursionError) as err:
        # ValueError: integers too long to convert; RecursionError: absurdly nested arrays
        text = str(err).splitlines()[0] if str(err) else type(err).__name__
        raise SceneError(f"{label}: invalid TOML: {text}") from None
    except OSError as err:
        raise SceneError(f"{label}: cannot read: {err.strerror}") from None
    _check_depth(raw, label)
    overrides = dict(overrides or {})
    if "simulation.steps" in overrides and isinstance(raw.get("simulation"), dict):
        raw["simulation"].pop("duration", None)
    for key, value in overrides.items():
        _set_path(raw, key, value, label)
    sweep = raw.pop("sweep", {})
    sweep = _check_sweep(sweep, label)
    n_runs = len(next(iter(sweep.values()))) if sweep else 1
    runs = []
    for i in range(n_runs):
        doc = copy.deepcopy(raw)
        values = {key: vals[i] for key, vals in sweep.items()}
        for key, value in values.items():
            _set_path(doc, key, value, label)
        where = f" (sweep value {i}: {values})" if sweep else ""
        runs.append(_build_run(doc, values, label, where, chunk))
    _distinct_labels(runs)
    meta = raw.get("scene", {})
    return Scene(
        name=meta.get("name", path.stem),
        description=meta.get("description", ""),
        source=path,
        runs=runs,
        sweep=sweep,
    )


#: Deepest nesting of tables and arrays a scene may have (the schema needs 5); deeper ones
#: would exhaust the recursion of the copies and checks below.
MAX_SCENE_NESTING = 32


def _check_depth(doc, label: str) -> None:
    """Refuse a document nested deeper than :data:`MAX_SCENE_NESTING` (iteratively)."""
    todo = [(doc, 1)]
    while todo:
        node, depth = todo.pop()
        if depth > MAX_SCENE_NESTING:
            raise SceneError(
                f"{label}: tables or arrays nested more than {MAX_SCENE_NESTING} levels deep"
            )
        children = node.values() if isinstance(node, dict) else node
        todo.extend((c, depth + 1) for c in children if isinstance(c, dict | list))


def _set_path(doc: dict, key: str, value, label: str) -> None:
    """Set ``doc[a][b]... = value`` for the key path ``"a.b..."`` (integers index arrays)."""
    parts = [int(p) if re.fullmatch(r"[0-9]+", p) else p for p in key.split(".")]
    node = doc
    for i, part in enumerate(parts):
        where = ".".join(map(str, parts[:i])) or "the document"
        last = i == len(parts) - 1
        if isinstance(node, dict) and isinstance(part, str):
            if last:
                node[part] = value
            else:
                node = node.setdefault(part, {})
        elif isinstance(node, list) and isinstance(part, int) and part < len(node):
            if last:
                node[part] = value
            else:
                node = node[part]
        else:
            raise SceneError(
                f"{label}: {quote(key)}: cannot set it, {where} has no key {quote(str(part))}"
            )


def _check_sweep(sweep, label: str) -> dict:
    if not isinstance(sweep, dict):
        raise SceneError(f"{label}: sweep: must be a table of key path = [values]")
    for key in sweep:
        if not key or any(not part for part in key.split(".")):
            raise SceneError(f"{label}: {join('sweep', key)}: not a key path like material.alpha")
    lengths = set()
    for key, values in sweep.items():
        if not isinstance(values, list) or not values:
            raise SceneError(f"{label}: {join('sweep', key)}: must be a non-empty array of values")
        lengths.add(len(values))
    if len(lengths) > 1:
        raise SceneError(f"{label}: sweep: all value lists must have the same length")
    return sweep


def _build_run(doc: dict, values: dict, label: str, where: str, chunk: int | None = None) -> Run:
    try:
        doc = validate(doc, SCENE)
    except SchemaError as err:
        raise SceneError(f"{label}: {err}{where}") from None
    sim, out = doc["simulation"], doc["output"]
    dt = sim["dt"]
    if "tolerance" in sim and sim["scheme"] == "explicit":
        raise SceneError(
            f"{label}: simulation.tolerance: adaptive substeps are for the schemes implicit "
            f"and alpha (the explicit step is bounded by stability){where}"
        )
    if "steps" in sim and "duration" in sim:
        raise SceneError(f"{label}: simulation: give steps or duration, not both{where}")
    steps = sim.get("steps") or (
        _steps(sim["duration"], dt) if "duration" in sim else DEFAULT_STEPS
    )
    if steps > MAX_STEPS:
        raise SceneError(f"{label}: simulation: {steps:.3g} steps, more than {MAX_STEPS}{where}")
    try:
        limits.check_run(doc, steps, chunk)
    except limits.LimitError as err:
        raise SceneError(f"{label}: {err}{where}") from None
    if "curves" not in doc and "strands" not in doc:
        raise SceneError(
            f"{label}: curves: missing required key (an array of tables; or grow strands with "
            f"[[strands]]){where}"
        )
    tables = doc.get("curves", []) + doc.get("strands", [])
    if _all_zero(doc.get("material", {}).get("mu", 1.0)) and not any(
        "mu" in c.get("material", {}) for c in tables
    ):
        raise SceneError(f"{label}: material.mu: the mass density is zero everywhere{where}")
    bodies = [
        _build_body(doc, c, f"curves[{i}]", label, where)
        for i, c in enumerate(doc.get("curves", []))
    ]
    for i, spec in enumerate(doc.get("strands", [])):
        bodies += _grow_bodies(doc, spec, f"strands[{i}]", label, where)
    return Run(
        label=_run_label(values),
        values=values,
        document=doc,
        bodies=bodies,
        dt=dt,
        steps=steps,
        every=out["every"],
        scheme=sim["scheme"],
        inertia=sim["inertia"],
        mass=sim["mass"],
        rho_inf=float(sim["rho_inf"]),
        rest=sim.get("rest"),
        tolerance=sim.get("tolerance"),
        monitor=sim["monitor"],
        grid=parse_grid(sim["grid"]),
        grid_tolerance=float(sim["grid_tolerance"]),
        export_grid=tuple(out["grid"]) if "grid" in out else None,
        source=label,
    )


def _steps(duration: float, dt: float) -> float:
    n = duration / dt
    return max(1, math.ceil(n - 1e-9)) if math.isfinite(n) else math.inf


def _all_zero(density) -> bool:
    if isinstance(density, list):
        return all(_all_zero(d) for d in density)
    if isinstance(density, dict):
        return not any(density["along_u"])
    return density == 0


def _distinct_labels(runs: list) -> None:
    """Suffix ``_2``, ``_3``... to runs whose labels (their output folders) coincide."""
    seen: dict[str, int] = {}
    for i, run in enumerate(runs):
        count = seen[run.label] = seen.get(run.label, 0) + 1
        if count > 1:
            runs[i] = dataclasses.replace(run, label=f"{run.label}_{count}")


def _run_label(values: dict) -> str:
    return run_label((k.split(".")[-1], v) for k, v in values.items())


def _build_body(doc: dict, spec: dict, path: str, label: str, where: str) -> Body:
    try:
        curve = DiskBSpline(spec["disks"], spec["degree"], spec.get("knots"))
    except DDBSCError as err:
        raise SceneError(f"{label}: {path}: {err}{where}") from None
    material_spec = dict(doc.get("material", {})) | spec.get("material", {})
    try:
        material = build_material(material_spec, curve.domain)
    except DDBSCError as err:
        raise SceneError(f"{label}: {path}.material: {err}{where}") from None
    constraints = list(doc.get("constraints", [])) + list(spec.get("constraints", []))
    forces = list(doc.get("forces", [])) + list(spec.get("forces", []))
    body = Body(spec.get("name", path), curve, material, constraints, forces, path, material_spec)
    from .build import check_references

    try:
        check_references(body)
    except SchemaError as err:
        raise SceneError(f"{label}: {path}: {err}{where}") from None
    return body


#: Keys of a ``[[strands]]`` table that are :func:`~ddbsc.scenes.hair.grow_strands`'s
#: arguments of the same name.
GROW_KEYS = (
    "length",
    "radius",
    "disks",
    "degree",
    "direction",
    "fan",
    "direction_spread",
    "length_spread",
    "radius_spread",
    "taper",
    "bend",
    "bend_spread",
    "curl",
    "curl_spread",
    "waves",
    "seed",
)


def _grow_bodies(doc: dict, spec: dict, path: str, label: str, where: str) -> list[Body]:
    """The bodies of a ``[[strands]]`` table: one per strand, sharing one material and the
    table's constraints and forces (checked once: every strand has the same disks)."""
    from ..geometry.bspline import clamped_uniform_knots
    from ..geometry.validity import StateCheck
    from .build import check_references
    from .hair import grow_strands

    roots = {k: v for k, v in spec["roots"].items() if k != "jitter"}
    try:
        disks = grow_strands(
            spec["count"],
            roots=roots,
            jitter=spec["roots"]["jitter"],
            **{k: spec[k] for k in GROW_KEYS},
        )
        knots = clamped_uniform_knots(spec["disks"], spec["degree"])
        # one vectorised check of every strand: exactly what DiskBSpline accepts
        StateCheck(knots, spec["degree"], spec["count"]).check(disks.ravel())
    except DDBSCError as err:
        raise SceneError(f"{label}: {path}: {err}{where}") from None
    material_spec = dict(doc.get("material", {})) | spec.get("material", {})
    try:
        material = build_material(material_spec, (float(knots[0]), float(knots[-1])))
    except DDBSCError as err:
        raise SceneError(f"{label}: {path}.material: {err}{where}") from None
    constraints = list(doc.get("constraints", [])) + list(spec.get("constraints", []))
    forces = list(doc.get("forces", [])) + list(spec.get("forces", []))
    name = spec.get("name", path)
    degree = spec["degree"]
    bodies = [
        Body(
            f"{name}-{i}",
            DiskBSpline.construct_fast(np.ascontiguousarray(d), degree, knots),
            material,
            constraints,
            forces,
            f"{path}[{i}]",
            material_spec,
        )
        for i, d in enumerate(disks)
    ]
    try:
        check_references(bodies[0])
    except SchemaError as err:
        raise SceneError(f"{label}: {path}: {err}{where}") from None
    return bodies


def density_function(spec, domain: tuple[float, float]):
    """A scene density as a :class:`Material` density: a float or a callable ``f(u, v)``.

    ``{along_u = [a, b, c]}`` is interpolated linearly at evenly spaced parameters over the
    curve's domain (or at ``u = [...]`` if given).
    """
    if not isinstance(spec, dict):
        return float(spec)
    vals = np.asarray(spec["along_u"], dtype=float)
    if "u" in spec:
        us = np.asarray(spec["u"], dtype=float)
    else:
        us = np.linspace(*domain, len(vals)) if len(vals) > 1 else np.array([domain[0]])

    def density(u, v):
        return np.interp(np.asarray(u, dtype=float), us, vals) + 0.0 * np.asarray(v)

    density.spec = spec
    return density


def build_material(spec: dict, domain: tuple[float, float]) -> Material:
    """A :class:`Material` from a validated ``[material]`` table (unset densities: defaults)."""
    kwargs = {}
    for key, value in spec.items():
        if isinstance(value, list):
            kwargs[key] = tuple(density_function(x, domain) for x in value)
        else:
            kwargs[key] = density_function(value, domain)
    return Material(**kwargs)
