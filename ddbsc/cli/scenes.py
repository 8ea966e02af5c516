"""``ddbsc scenes``: list the built-in scenes with their one-line descriptions."""

from __future__ import annotations

import argparse

from .common import EXIT_OK

HELP = "list the built-in scenes"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """``ddbsc scenes`` takes no arguments."""


def run(args: argparse.Namespace) -> int:
    """Print one line per built-in scene: its name and its description."""
    from ..scenes import builtin_scenes

    scenes = builtin_scenes()
    width = max(map(len, scenes))
    for name, description in scenes.items():
        print(f"{name:<{width}}  {description}")
    return EXIT_OK
