"""Scene files: a TOML schema, its loader, a runner, and the built-in scenes of the paper.

The reference of every key is ``docs/scenes.md`` (generated from the schema by
:mod:`ddbsc.scenes.reference`; ``ddbsc schema`` writes a JSON Schema). In short (the schema is
:data:`ddbsc.scenes.schema.SCENE`; every table is optional except ``[[curves]]``)::

    [scene]
    name = "my-scene"                 # default: the file name
    description = "one line for `ddbsc scenes`"

    [material]                        # densities: a number >= 0, or values along u,
    mu = 30                           #   linearly interpolated over the curve's domain:
    gamma = 10                        #   mu = { along_u = [30, 10] }   (optional u = [...])
    alpha = 40                        # or [alpha11, alpha22]
    beta = 10                         # or [beta11, beta12, beta22]

    [simulation]
    scheme = "implicit"               # or "explicit"
    inertia = "consistent"            # or "paper"
    mass = "current"                  # or "extrapolate"
    dt = 0.008
    duration = 0.32                   # or steps = 40 (default 100 steps)
    grid = "gauss"                    # assembly grid: "gauss" (default), "gauss:Q,NV",
                                      #   "NU,NV" or [NU, NV] (the paper's), "aligned:M,NV"

    [output]
    every = 2                         # save every 2nd step (and the last)
    grid = [81, 21]                   # exported region mesh

    [[curves]]                        # one or more; each is simulated on its own
    name = "stroke"
    disks = [[100, 500, 30], ...]     # rows [x, y, r]
    degree = 3                        # optional knots = [...]
    material = { mu = 10 }            # optional per-curve overrides
    constraints = [...]               # optional per-curve additions, like [[constraints]]
    forces = [...]

    [[constraints]]                   # applied to every curve
    type = "fix_ends"                 # coords = "xy" (any of x, y, r)
    # fix_middle (coords), fix_disks (disks = [0, 1], coords = "xyr"), constant_radii,
    # pin_point (u, optional position = [x, y]), linear (A = [[...]], b = [...]: A p + b = 0)

    [[forces]]                        # applied to every curve
    type = "distributed"              # value = [fx, fy] per unit parameter area
    # gravity (g = [gx, gy]: the force mu g), normal (along_u = [...]: a follower load
    # along the current skeleton normal), point (u, v = 0, force = [fx, fy]),
    # disk (disk = i, force = [fx, fy, fr] on that disk's coordinates)
    profile = { type = "sinusoid", frequency = 0.8, amplitude = 0.5, offset = 0.5 }
    # profiles: constant (value = 1), ramp (duration), sinusoid (frequency, amplitude = 1,
    # offset = 0, phase = 0): offset + amplitude sin(2 pi frequency t + phase), gust (start,
    # rise, hold, fall, amplitude, base), keyframes (times, values, interpolation), and
    # product / sum (of = [profile, ...])

    [sweep]                           # one run per value, each in its own sub-folder
    "material.alpha" = [40, 80, 160]  # several keys: lists of equal length, zipped

Loading checks all of it; the first problem raises one :class:`~ddbsc.SceneError` naming the
file and the key path (``scene.toml: forces[0].profile.frequency: must be > 0, got 0.0``).

>>> from ddbsc.scenes import builtin_scenes, load_scene
>>> "experiment-1" in builtin_scenes()
True
>>> scene = load_scene("experiment-1", {"simulation.steps": 2})
>>> scene.runs[0].steps
2
"""

from __future__ import annotations

from .loader import Body, Run, Scene, builtin_scenes, load_scene, scene_path
from .runner import run_scene

__all__ = ["Body", "Run", "Scene", "builtin_scenes", "load_scene", "run_scene", "scene_path"]
