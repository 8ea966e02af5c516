"""The source checkout's ``validation/`` suite, for ``ddbsc validate`` and ``ddbsc compare``.

The suite is a tool of the checkout, not installed with the package: it is looked for
beside the ``ddbsc`` package that runs (an editable install or a checkout on ``sys.path``),
then in the current folder, and imported from there.
"""

from __future__ import annotations

import importlib
import sys
from pathlib import Path
from types import ModuleType


def suite_roots() -> list[Path]:
    """Folders that may hold ``validation/``: the one holding this ``ddbsc``, then the cwd."""
    return [Path(__file__).resolve().parents[2], Path.cwd()]


def find_suite(roots: list[Path]) -> Path | None:
    """The first of ``roots`` with a ``validation/report.py``, or None."""
    for root in roots:
        if (root / "validation" / "report.py").is_file():
            return root
    return None


def load_suite_module(root: Path, name: str) -> ModuleType:
    """Import ``validation.<name>`` of the checkout ``root`` (put first on ``sys.path``).

    Raises
    ------
    ImportError
        If it cannot be imported, or another package named ``validation`` came first.
    """
    if str(root) not in sys.path:
        sys.path.insert(0, str(root))
    module = importlib.import_module(f"validation.{name}")
    origin = getattr(module, "__file__", None)
    if origin is not None and Path(origin).resolve().parent != (root / "validation").resolve():
        raise ImportError(f"validation.{name} was imported from {origin}, not from {root}")
    return module
