"""The scene reference, generated: ``docs/scenes.md``, a JSON Schema, and starting scenes.

Everything here is read from the schema (:data:`ddbsc.scenes.schema.SCENE`) and the
registry of scene types (:mod:`ddbsc.scenes.registry`), so that the reference cannot drift
from what the loader accepts; ``tests/test_scene_reference.py`` holds ``docs/scenes.md``
equal to :func:`markdown` (``ddbsc schema --format markdown -o docs/scenes.md`` rewrites it)
and checks every example in it.
"""

from __future__ import annotations

import json
import string
from pathlib import Path

from . import registry
from .gridspec import SPELLINGS
from .schema import DENSITY_TABLE, SCENE, Field, Union

TEMPLATES_DIR = Path(__file__).resolve().parent / "templates"

#: Templates of ``ddbsc new`` and what each is.
TEMPLATES = {
    "stroke": "a brush stroke held at both ends, sagging under a load",
    "hair": "three strands fixed at the roots, blown by a gust",
    "pole": "a carrying pole held in the middle, keyframed loads at both ends",
}

#: The JSON Schema dialect of :func:`json_schema`.
DIALECT = "https://json-schema.org/draft/2020-12/schema"

_TYPE_NAMES = {
    "number": "number",
    "int": "integer",
    "str": "string",
    "bool": "boolean",
    "list": "array",
    "table": "table",
    "tables": "array of tables",
    "density": "density",
    "grid": "grid",
    "any": "any",
}


# -- TOML text ------------------------------------------------------------------------------
def toml_value(value) -> str:
    """A value as inline TOML (numbers, strings, booleans, arrays, inline tables)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int | float):
        return repr(value)
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, list):
        return "[" + ", ".join(toml_value(x) for x in value) + "]"
    if isinstance(value, dict):
        return "{ " + ", ".join(f"{k} = {toml_value(v)}" for k, v in value.items()) + " }"
    raise TypeError(f"no TOML for {type(value).__name__}")


def example_table(kind: str, name: str) -> str:
    """The registered example of a type as a TOML snippet for a 5-disk curve on [0, 1].

    A constraint or a force is an ``[[constraints]]`` / ``[[forces]]`` entry; a profile is
    the ``profile`` of a gravity force.
    """
    entry = registry.lookup(kind, name)
    if kind == "profile":
        profile = {"type": name} | entry.example
        return '[[forces]]\ntype = "gravity"\ng = [0, -1]\nprofile = ' + toml_value(profile)
    lines = [f"[[{kind}s]]", f"type = {json.dumps(name)}"]
    lines += [f"{k} = {toml_value(v)}" for k, v in entry.example.items()]
    return "\n".join(lines)


# -- the Markdown reference ---------------------------------------------------------------
def _type_text(spec: Field) -> str:
    if spec.kind == "density" and spec.count > 1:
        return f"density or {spec.count} densities"
    if spec.kind == "table" and isinstance(spec.table, Union):
        return f"{spec.table.kind} table"
    if spec.kind == "tables" and isinstance(spec.table, Union):
        return f"array of {spec.table.kind} tables"
    return _TYPE_NAMES[spec.kind]


def _allowed(spec: Field) -> str:
    text = getattr(spec.check, "text", "")
    if spec.kind == "number" and not text:
        text = "finite"
    if spec.kind == "density":
        text = ">= 0"
    return text


def _cell(text: str) -> str:
    return str(text).replace("|", "\\|").replace("\n", " ")


def _default(spec: Field) -> str:
    if spec.required:
        return "**required**"
    if spec.default is None or spec.default == {}:
        return ""
    return f"`{toml_value(spec.default)}`"


def fields_table(fields: dict) -> str:
    """A Markdown table of a schema table's keys: type, default, unit, allowed, meaning."""
    rows = [
        "| key | type | default | unit | allowed | meaning |",
        "| --- | --- | --- | --- | --- | --- |",
    ]
    for key, spec in fields.items():
        cells = [f"`{key}`", _type_text(spec), _default(spec), spec.unit, _allowed(spec), spec.doc]
        rows.append("| " + " | ".join(_cell(c) for c in cells) + " |")
    return "\n".join(rows)


_INTRO = """\
# Scene files

<!-- Generated from ddbsc/scenes/schema.py and the scene-type registry by
     `ddbsc schema --format markdown -o docs/scenes.md`; do not edit by hand. -->

A scene is a TOML file: one or more curves (control disks `[x, y, r]`), a material, the
constraints and forces on them and how to step them in time. `ddbsc run FILE` runs it,
`ddbsc render DIR` draws what it wrote. Every table is optional except `[[curves]]`. Loading
checks everything and stops at the first problem with one message naming the file and the
key path (`scene.toml: forces[0].profile.frequency: must be > 0, got 0.0`).

Starting points: `ddbsc new NAME --template stroke|hair|pole` writes a commented scene that
runs; `ddbsc import-svg FILE.svg` turns the strokes of a vector drawing into one; `ddbsc
schema -o scene.schema.json` writes a JSON Schema of scene files, for editors that complete
and check TOML against one (e.g. Taplo / Even Better TOML:
`#:schema ./scene.schema.json` on the first line).

A small scene that runs as it is:

```toml
[scene]
name = "sag"
description = "a stroke held at both ends, sagging"

[material]
mu = 30
gamma = 10
alpha = 40
beta = 10

[simulation]
dt = 0.008
steps = 20

[[curves]]
disks = [[100, 500, 30], [153.3, 500, 34.6], [260, 500, 42.9], [420, 500, 50.9],
         [580, 500, 50.9], [740, 500, 42.9], [846.7, 500, 34.6], [900, 500, 30]]

[[constraints]]
type = "fix_ends"

[[forces]]
type = "distributed"
value = [0, -1e5]
```

## Place the disks at the Greville abscissae

The curve's parameter u runs over the knots (default: clamped uniform on [0, 1]) and the
tension term pulls on the parametric speed |c'(u)|, not on the length. Control disks spaced
evenly along a straight stroke give a speed that is not constant (slower near the ends of a
clamped curve), so at the first step the tension drags the inner disks towards the ends: a
long stroke jolts and may explode. Put the disk centres at the **Greville abscissae** (the
averages of `degree` consecutive inner knots, mapped onto the stroke by arc length), as the
built-in scenes do: then a straight skeleton has constant speed. In Python,
`ddbsc.geometry.fit.greville_disks(points, radii, n_disks)` places disks so along a
hand-drawn polyline, and `DiskBSpline.fit(points, radii, degree, tol)` fits a curve to
sampled points; `ddbsc import-svg` uses the fit.

## Units

Lengths, masses and forces are in the scene's own units (the built-in scenes use pixel-like
units, a few hundred across); times are in seconds. Densities are per unit area of the
parameter rectangle u x v (v in [-1, 1] across the curve), not per unit drawn area; the
`distributed` force is per unit parameter area too.

## Grids

`simulation.grid` says where the energy integrals are evaluated. The same spellings work in
a scene, in a `[sweep]` table, with `ddbsc run/sweep --grid` and with `--set
simulation.grid=...`; `summary.json` records the grid each run used (`kind`, `shape`,
`points`, `rule`, which spells it again):

- `"gauss"`: the default, Gauss points with exact derivatives of J, the rule chosen
  per curve (`ddbsc.assembly.default_grid`);
- `"gauss:Q,NV"`: Q Gauss points in every knot span, NV across v (2 to 64 each);
- `"NU,NV"`, `[NU, NV]` or `"uniform:NU,NV"`: the paper's finite differences on its
  uniform NU x NV grid (section 6.1);
- `"aligned"`: the paper's finite differences on a knot-aligned grid at a matching
  resolution (`ddbsc.assembly.finite_difference_grid`);
- `"aligned:M,NV"`: finite differences with M intervals in every knot span (each interior
  knot on both sides, which keeps the cubic bending term second order), NV nodes across v.

`ddbsc compare SCENE` measures, for the scene's own curves, how far each kind is from an
independent quadrature and what it costs.

## From the command line

`ddbsc run SCENE --set KEY=VALUE` sets any key path before loading (`--set
material.alpha=80`, `--set curves.0.degree=4`, `--set simulation.grid=gauss:6,4`; integers
index arrays); values are TOML (`10`, `[1, 2]`, `"text"`) or bare strings. `--grid`,
`--scheme`, `--dt`, `--steps` and `--every` are shortcuts for their keys. `ddbsc sweep SCENE
--set KEY=V1,V2` runs every combination of the values; the comma inside a grid spelling such
as `gauss:6,4` does not split it.
"""


def markdown() -> str:
    """The scene reference ``docs/scenes.md``."""
    out = [_INTRO]
    out += ["## Tables", ""]
    out += [
        "The keys of each table: their type, default, unit, the values allowed and what "
        "they mean. A **density** is a number >= 0 or a table "
        "`{ along_u = [...], u = [...] }` of values along u, linearly interpolated (at "
        "evenly spaced parameters over the curve's domain, or at `u`); `alpha` also takes "
        "`[alpha11, alpha22]` (along u, across v) and `beta` `[beta11, beta12, beta22]`. "
        f"A **grid** is `[nu, nv]` or one of {SPELLINGS} (see Grids).",
        "",
    ]
    for key, spec in SCENE.items():
        header = f"[[{key}]]" if spec.kind == "tables" else f"[{key}]"
        out += [f"### `{header}`", "", spec.doc[0].upper() + spec.doc[1:] + ".", ""]
        table = spec.table
        if isinstance(table, dict):
            out += [fields_table(table), ""]
        elif isinstance(table, Union):
            out += [f"One of the {table.kind} types below, by its `type` key.", ""]
        elif key == "sweep":
            out += [
                "Key paths and lists of values: one run per position, the lists zipped (all "
                "of the same length); each run writes its own sub-folder.",
                "",
                '```toml\n[sweep]\n"material.alpha" = [20, 40]\n"simulation.grid" = '
                '["gauss", "85,21"]\n```',
                "",
            ]
    out += ["### Densities as tables", "", fields_table(DENSITY_TABLE), ""]
    titles = {
        "constraint": "Constraint types",
        "force": "Force types",
        "profile": "Time profiles",
    }
    notes = {
        "constraint": "Entries of `[[constraints]]` (every curve) or of a curve's `constraints`.",
        "force": "Entries of `[[forces]]` (every curve) or of a curve's `forces`; each takes an "
        "optional `profile`, its time profile scale(t).",
        "profile": "The `profile` table of a force: the force is multiplied by scale(t). "
        "`product` and `sum` combine profiles (`of = [...]`, nested up to 16 deep). Each "
        "example below is the profile of a gravity force.",
    }
    for kind in registry.KINDS:
        out += [f"## {titles[kind]}", "", notes[kind], ""]
        for name, entry in registry.types(kind).items():
            out += [f"### `{name}`", "", (entry.doc or name).rstrip(".") + ".", ""]
            if entry.fields:
                out += [fields_table(dict(entry.fields)), ""]
                for key, spec in entry.fields.items():  # keys of its sub-tables
                    if spec.kind == "table" and isinstance(spec.table, dict):
                        out += [f"Keys of `{key}`:", "", fields_table(spec.table), ""]
            else:
                out += ["No keys besides `type`.", ""]
            out += ["```toml", example_table(kind, name), "```", ""]
    return "\n".join(out).rstrip() + "\n"


# -- the JSON Schema ------------------------------------------------------------------------
def _field_schema(spec: Field) -> dict:
    extra = dict(getattr(spec.check, "json_schema", {}))
    doc = spec.doc + (f" ({spec.unit})" if spec.unit else "")
    if spec.kind == "density":
        one = {"$ref": "#/$defs/density"}
        out = (
            {
                "oneOf": [
                    one,
                    {"type": "array", "items": one, "minItems": spec.count, "maxItems": spec.count},
                ]
            }  # fmt: skip
            if spec.count > 1
            else one
        )
    elif spec.kind in ("table", "tables"):
        if isinstance(spec.table, Union):
            inner = {"$ref": f"#/$defs/{spec.table.kind}"}
        elif spec.table is not None:
            inner = _object(spec.table)
        else:
            inner = {"type": "object"}
        out = inner if spec.kind == "table" else {"type": "array", "items": inner}
        out = out | extra
    elif spec.kind == "grid":
        out = extra
    elif spec.kind == "any":
        out = {}
    else:
        kind = {"number": "number", "int": "integer", "str": "string", "bool": "boolean"}
        out = {"type": kind.get(spec.kind, "array")} | extra
    if doc:
        out = out | {"description": doc}
    if spec.default is not None and spec.default != {}:
        out = out | {"default": spec.default}
    return out


def _object(fields: dict, type_name: str | None = None) -> dict:
    properties = {key: _field_schema(spec) for key, spec in fields.items()}
    required = [key for key, spec in fields.items() if spec.required]
    if type_name is not None:
        properties = {"type": {"const": type_name}} | properties
        required = ["type", *required]
    out = {"type": "object", "properties": properties, "additionalProperties": False}
    return out | ({"required": required} if required else {})


def json_schema() -> dict:
    """A JSON Schema (draft 2020-12) of scene files, for editors that check TOML with one.

    It says what the schema's types and checks say; what only the loader can check against
    a curve (disk indices in range, a knot vector's length, a linear constraint's sizes) is
    left to ``ddbsc run``.
    """
    defs = {
        "density": {
            "description": "a number >= 0, or values along u, linearly interpolated",
            "oneOf": [{"type": "number", "minimum": 0}, _object(DENSITY_TABLE)],
        }
    }
    for kind in registry.KINDS:
        variants = [
            _object(dict(entry.fields), name) | {"title": name, "description": entry.doc}
            for name, entry in registry.types(kind).items()
        ]
        defs[kind] = {"description": registry.KINDS[kind], "oneOf": variants}
    scene = _object(SCENE)
    scene["properties"]["sweep"] = {
        "type": "object",
        "description": SCENE["sweep"].doc,
        "additionalProperties": {"type": "array", "minItems": 1},
    }
    return (
        {
            "$schema": DIALECT,
            "$id": "https://ddbsc.invalid/scene.schema.json",
            "title": "ddbsc scene file",
            "description": "A scene of dynamic disk B-spline curves (docs/scenes.md).",
        }
        | scene
        | {"$defs": defs}
    )


# -- starting scenes ------------------------------------------------------------------------
def new_scene(name: str, template: str = "stroke", file: str | None = None) -> str:
    """The text of a commented starting scene from one of :data:`TEMPLATES`.

    Parameters
    ----------
    name : str
        The scene's name (``[scene] name``).
    template : str
        A key of :data:`TEMPLATES`.
    file : str, optional
        The file it will be written to, quoted in its comments (default ``NAME.toml``).

    Raises
    ------
    KeyError
        For an unknown template.
    """
    if template not in TEMPLATES:
        raise KeyError(f"no template {template!r}; one of {', '.join(TEMPLATES)}")
    text = (TEMPLATES_DIR / f"{template}.toml").read_text()
    return string.Template(text).substitute(
        name=name.replace('"', "'"), file=file or f"{name}.toml"
    )


__all__ = [
    "TEMPLATES",
    "example_table",
    "fields_table",
    "json_schema",
    "markdown",
    "new_scene",
    "toml_value",
]
