"""Scene files: a TOML schema, its loader, a runner, and the built-in scenes of the paper.

>>> from ddbsc.scenes import builtin_scenes, load_scene
>>> "experiment-1" in builtin_scenes()
True
>>> scene = load_scene("experiment-1", {"simulation.steps": 2})
>>> scene.runs[0].steps
2
"""

from .loader import Body, Run, Scene, builtin_scenes, load_scene, scene_path
from .runner import run_scene

__all__ = ["Body", "Run", "Scene", "builtin_scenes", "load_scene", "run_scene", "scene_path"]
