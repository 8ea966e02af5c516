"""The package's import structure: no cycle, every module importable first, layers kept.

The import graph counts every ``import`` statement of a module: at its top, inside its
functions (a lazy import is still a dependency) and under ``if TYPE_CHECKING:`` alike. It
leaves out the edges between a package and its own submodules, both the implicit one (a
submodule's import runs its package's ``__init__``) and a package's imports of its
submodules: they are the package's own structure, not a dependency between layers. Whether
such a package imports in every order is :func:`test_every_module_imports_first`'s part.
"""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
PACKAGE = ROOT / "ddbsc"


def modules() -> dict[str, Path]:
    """Dotted name -> file of every module of ddbsc."""
    out = {}
    for path in sorted(PACKAGE.rglob("*.py")):
        parts = list(path.relative_to(ROOT).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts.pop()
        out[".".join(parts)] = path
    return out


MODULES = modules()


def _type_checking_only(tree: ast.AST) -> set[int]:
    """``id`` of the import nodes under ``if TYPE_CHECKING:`` (never run: no dependence)."""
    out = set()
    for node in ast.walk(tree):
        test = getattr(node, "test", None)
        if isinstance(node, ast.If) and (
            (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING")
            or (isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING")
        ):
            out.update(id(n) for stmt in node.body for n in ast.walk(stmt))
    return out


def _imports(tree: ast.AST):
    """Every import statement that runs, at the top or inside a function."""
    skip = _type_checking_only(tree)
    return (
        node
        for node in ast.walk(tree)
        if isinstance(node, ast.Import | ast.ImportFrom) and id(node) not in skip
    )


def _package(name: str) -> list[str]:
    """The package module ``name`` belongs to (itself for a package's ``__init__``)."""
    return name.split(".") if MODULES[name].name == "__init__.py" else name.split(".")[:-1]


def _source(node: ast.ImportFrom, package: list[str]) -> str:
    """The module a ``from ... import`` statement of a module in ``package`` reads."""
    if not node.level:
        return node.module or ""
    base = package[: len(package) - node.level + 1]
    return ".".join(base + ([node.module] if node.module else []))


def imported(name: str) -> set[str]:
    """The modules (of ddbsc or not) that module ``name`` imports anywhere in its code."""
    path = MODULES[name]
    package = _package(name)
    out = set()
    for node in _imports(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            out.update(alias.name for alias in node.names)
            continue
        target = _source(node, package)
        for alias in node.names:
            sub = f"{target}.{alias.name}"
            out.add(sub if sub in MODULES else target)
    return out - {name}


def graph() -> dict[str, set[str]]:
    """Module -> the ddbsc modules it imports, but for its own submodules."""
    return {
        name: {m for m in imported(name) & MODULES.keys() if not m.startswith(f"{name}.")}
        for name in MODULES
    }


def cycles(edges: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components with more than one module (Tarjan)."""
    index, low, stack, on_stack, out = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(edges[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                out.append(sorted(component))

    for v in sorted(edges):
        if v not in index:
            visit(v)
    return out


def test_the_graph_sees_the_package():
    edges = graph()
    assert {"ddbsc", "ddbsc.cli", "ddbsc.cli.run", "ddbsc.scenes.schema"} <= edges.keys()
    assert "ddbsc.cli.common" in imported("ddbsc.cli")  # `from .common import ...`
    assert "ddbsc.cli.common" not in edges["ddbsc.cli"]  # its own submodule
    assert "ddbsc.errors" in edges["ddbsc.cli"]
    assert "ddbsc.scenes" in edges["ddbsc.cli.run"]  # a function's `from ..scenes import`
    assert cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]


def test_no_import_cycle():
    assert cycles(graph()) == []


@pytest.mark.parametrize("library", ["ddbsc.sweep", "ddbsc.bench"])
def test_sweep_and_bench_are_libraries(library):
    """The commands import them, never the other way round; argparse is the commands'."""
    names = imported(library)
    assert "argparse" not in names
    assert not any(n == "ddbsc.cli" or n.startswith("ddbsc.cli.") for n in names)


def test_only_the_cli_parses_arguments():
    users = {
        name
        for name, path in MODULES.items()
        if "argparse" in imported(name) or ".add_argument(" in path.read_text()
    }
    assert users and all(name.startswith("ddbsc.cli") for name in users), users


def test_every_module_imports_first():
    """Each module imported into an interpreter holding no module of ddbsc (nor the repo's
    tools): an import-order cycle fails here even where the static graph has none."""
    skip = {"ddbsc.__main__", "ddbsc.cli.__main__"}  # they run the command
    code = (
        "import importlib, sys\n"
        f"names = {sorted(set(MODULES) - skip)!r}\n"
        "mine = ('ddbsc', 'validation', 'fem_reference')\n"
        "failed = []\n"
        "for name in names:\n"
        "    for key in [k for k in sys.modules if k.split('.')[0] in mine]:\n"
        "        del sys.modules[key]\n"
        "    try:\n"
        "        importlib.import_module(name)\n"
        "    except BaseException as err:\n"
        "        failed.append(f'{name}: {type(err).__name__}: {err}')\n"
        "print('\\n'.join(failed))\n"
    )
    result = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, timeout=300
    )
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == ""


# -- layers ----------------------------------------------------------------------------------
#: The order of dependence of docs/architecture.md: a module imports only from its own layer
#: and the ones before it. Layer 0 is the top-level modules every folder may use; the
#: libraries behind the commands (distributed, sweep, bench) sit between output and cli.
LAYERS = (
    ("ddbsc.errors", "ddbsc.limits", "ddbsc.material", "ddbsc.batched", "ddbsc.jit",
     "ddbsc.reduction", "ddbsc.declarations"),
    ("ddbsc.geometry",),
    ("ddbsc.assembly",),
    ("ddbsc.dynamics",),
    ("ddbsc.scenes",),
    ("ddbsc.output",),
    ("ddbsc.distributed", "ddbsc.sweep", "ddbsc.bench"),
    ("ddbsc.cli", "ddbsc.__main__"),
)  # fmt: skip

#: Imports across layers that the layer test accepts, each with its reason: the module, the
#: module it imports and why. Function-level imports count like the others.
LAYER_EXCEPTIONS = {
    # State's notebook display (to_meshio, to_pyvista, _repr_png_): the meshes are output's
    ("ddbsc.dynamics.simulation", "ddbsc.output.notebook"),
    # the runner hands frames, energies and checkpoints to the output writer
    ("ddbsc.scenes.runner", "ddbsc.output.export"),
    ("ddbsc.scenes.runner", "ddbsc.output.folder"),
    ("ddbsc.scenes.runner", "ddbsc.output.energies"),
    ("ddbsc.scenes.runner", "ddbsc.output.meshes"),
    ("ddbsc.scenes.runner", "ddbsc.output.writer"),
    ("ddbsc.scenes.runner", "ddbsc.output.layout"),
    ("ddbsc.scenes.runner", "ddbsc.output.summary"),
    ("ddbsc.scenes.runner", "ddbsc.output.checkpoint"),
    # a run's name in its folder is spelled by the run folder's owner
    ("ddbsc.scenes.loader", "ddbsc.output.layout"),
    # the output an estimate counts depends on a scene's grid spelling
    ("ddbsc.limits", "ddbsc.scenes.gridspec"),
}


def layer(name: str) -> int | None:
    """The layer of module ``name`` (None for the package ``ddbsc`` itself: the public API
    gathers every layer)."""
    for i, prefixes in enumerate(LAYERS):
        if any(name == p or name.startswith(f"{p}.") for p in prefixes):
            return i
    return None


def test_every_module_has_a_layer():
    assert [m for m in MODULES if m != "ddbsc" and layer(m) is None] == []


def test_layers_import_only_from_the_ones_before():
    """Every import of a ddbsc module, at the top or inside a function: from its own layer
    or an earlier one."""
    wrong = sorted(
        f"{name} (layer {layer(name)}) imports {target} (layer {layer(target)})"
        for name in MODULES
        if layer(name) is not None
        for target in imported(name) & MODULES.keys()
        if target != "ddbsc"
        and layer(target) > layer(name)
        and (name, target) not in LAYER_EXCEPTIONS
    )
    assert wrong == []


def package_graph() -> dict[str, set[str]]:
    """:func:`graph` with a package's own imports of its submodules and a submodule's
    imports from its package's ``__init__`` (``from . import X``): the cycles a package and
    its modules can make (the root ``ddbsc``, which gathers the public API, left out)."""
    edges = {name: set(imported(name) & MODULES.keys()) - {"ddbsc"} for name in MODULES}
    return {name: targets for name, targets in edges.items() if name != "ddbsc"}


def test_no_import_cycle_through_a_package():
    assert cycles(package_graph()) == []


#: Private names imported from another package that the test accepts (module, name).
PRIVATE_EXCEPTIONS: set[tuple[str, str]] = set()


def private_imports(name: str) -> set[str]:
    """``module.name`` of every private name (``_x``) that module ``name`` imports from a
    module of another package of ddbsc."""
    path = MODULES[name]
    package = _package(name)
    out = set()
    for node in _imports(ast.parse(path.read_text(), str(path))):
        target = _source(node, package) if isinstance(node, ast.ImportFrom) else ""
        if target not in MODULES:
            continue
        for alias in node.names:
            private = alias.name.startswith("_") and not alias.name.startswith("__")
            if private and _package(target) != package:
                out.add(f"{target}.{alias.name}")
    return out


def test_no_private_name_from_another_package():
    wrong = sorted(
        f"{name} imports {what}"
        for name in MODULES
        for what in private_imports(name)
        if (name, what) not in PRIVATE_EXCEPTIONS
    )
    assert wrong == []
