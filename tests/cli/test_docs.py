"""Every Python block of README.md and docs/*.md runs as written, and the docstring examples
of the public API pass.

A file's ```python blocks run in order in one namespace (a later block may use what an
earlier one defined), in a temporary working directory, within :data:`SECONDS` per file;
each file's blocks print what they show. Signatures that are not a program are in ```text
blocks (docs/architecture.md, "Contract").
"""

import doctest
import importlib
import re
import signal
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
README = ROOT / "README.md"
DOCS = [README, *sorted((ROOT / "docs").glob("*.md"))]
#: The time bound of one file's blocks, in seconds: generous, for a loaded shared machine
#: (they take a few seconds each once numba's cache is warm).
SECONDS = 300
MODULES = [
    "ddbsc.geometry.curve",
    "ddbsc.material",
    "ddbsc.assembly",
    "ddbsc.dynamics.constraints.path",
    "ddbsc.dynamics.constraints.reduction",
    "ddbsc.dynamics.simulation",
    "ddbsc.scenes",
]


def python_blocks(text: str) -> list[str]:
    return re.findall(r"^```python\n(.*?)^```", text, flags=re.S | re.M)


def with_blocks() -> list[Path]:
    return [path for path in DOCS if python_blocks(path.read_text())]


def test_the_readme_and_the_guides_have_python_examples():
    names = {path.name for path in with_blocks()}
    assert {"README.md", "dynamics.md", "rest-shapes.md"} <= names


def test_no_python_block_hides_under_another_fence():
    """A block opened as ```py or ```Python would escape the test: there is none."""
    for path in DOCS:
        assert not re.search(r"^```(py|Python|python3|pycon)\s*$", path.read_text(), re.M), path


class _OverTime(Exception):
    pass


def _over_time(signum, frame):
    raise _OverTime


@pytest.mark.parametrize("path", with_blocks(), ids=lambda path: path.name)
def test_the_python_blocks_of_a_file_run_in_order(path, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    namespace = {"__name__": f"__{path.stem}__"}
    start = time.perf_counter()
    previous = signal.signal(signal.SIGALRM, _over_time)
    signal.alarm(SECONDS)
    try:
        for index, code in enumerate(python_blocks(path.read_text())):
            where = f"{path.relative_to(ROOT)} block {index}"
            try:
                exec(compile(code, where, "exec"), namespace)
            except _OverTime:
                pytest.fail(f"{path.name}: its blocks take more than {SECONDS} s (at {where})")
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, previous)
    assert capsys.readouterr().out, f"{path.name}: the examples print what they show"
    assert time.perf_counter() - start < SECONDS


@pytest.mark.parametrize("name", MODULES)
def test_docstring_examples(name):
    result = doctest.testmod(importlib.import_module(name), optionflags=doctest.ELLIPSIS)
    assert result.attempted > 0 and result.failed == 0
