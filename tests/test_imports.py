"""The import graph of sb3_drag has no cycle (imports inside functions count; ``if TYPE_CHECKING:`` ones do not)."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "sb3_drag"


def module_name(path: Path) -> str:
    parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


class Imports(ast.NodeVisitor):
    """The modules of ``known`` that a module's code imports, wherever the import statement is."""

    def __init__(self, module: str, is_package: bool, known: set[str]) -> None:
        self.module, self.is_package, self.known, self.found = module, is_package, known, set[str]()

    def visit_If(self, node: ast.If) -> None:
        if "TYPE_CHECKING" in ast.unparse(node.test):  # for the type checker only
            for statement in node.orelse:
                self.visit(statement)
        else:
            self.generic_visit(node)

    def visit_Import(self, node: ast.Import) -> None:
        self.found |= {alias.name for alias in node.names} & self.known

    def visit_ImportFrom(self, node: ast.ImportFrom) -> None:
        base = node.module or ""
        if node.level:  # relative: from the package the module is in
            package = self.module.split(".") if self.is_package else self.module.split(".")[:-1]
            base = ".".join(package[: len(package) - node.level + 1] + ([node.module] if node.module else []))
        for alias in node.names:  # ``from pkg import submodule`` imports the submodule
            name = f"{base}.{alias.name}" if f"{base}.{alias.name}" in self.known else base
            if name in self.known:
                self.found.add(name)


def import_graph() -> dict[str, set[str]]:
    paths = {module_name(p): p for p in PACKAGE.rglob("*.py")}
    graph = {}
    for module, path in paths.items():
        visitor = Imports(module, path.name == "__init__.py", set(paths))
        visitor.visit(ast.parse(path.read_text(), str(path)))
        graph[module] = visitor.found - {module}
    return graph


def find_cycle(graph: dict[str, set[str]]) -> list[str]:
    """One cycle of the graph as its modules in order (the first one back at the end), or ``[]``."""
    state: dict[str, str] = {}  # "open" while on the path, "done" after
    path: list[str] = []

    def visit(node: str) -> list[str]:
        state[node] = "open"
        path.append(node)
        for target in sorted(graph[node]):
            if state.get(target) == "open":
                return path[path.index(target) :] + [target]
            if target not in state and (cycle := visit(target)):
                return cycle
        state[node] = "done"
        path.pop()
        return []

    for node in sorted(graph):
        if node not in state and (cycle := visit(node)):
            return cycle
    return []


def test_the_cycle_finder_finds_cycles() -> None:
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert find_cycle({"a": {"b", "c"}, "b": {"c"}, "c": set()}) == []


def test_the_graph_sees_function_level_and_relative_imports_but_not_type_checking_ones() -> None:
    graph = import_graph()
    assert "sb3_drag.representation" in graph["sb3_drag.zoo.results"]  # imported inside Run.representation
    assert "sb3_drag.representation.config" not in graph["sb3_drag.representation.methods"]  # TYPE_CHECKING only
    assert "sb3_drag.files" in graph["sb3_drag.representation.representation"]


def test_the_import_graph_of_sb3_drag_has_no_cycle() -> None:
    assert find_cycle(import_graph()) == []


#: the library's old homes of the harness's commands: they forward to sb3_drag.zoo by name only
SHIMS = {"sb3_drag.plots", "sb3_drag.sweep", "sb3_drag.check"}
HARNESS = "sb3_drag.zoo"


def is_harness(module: str) -> bool:
    return module == HARNESS or module.startswith(HARNESS + ".")


def test_the_library_imports_nothing_of_the_harness() -> None:
    """sb3_drag as SB3 is to rl-zoo: no import arrow from the library into ``sb3_drag.zoo``."""
    graph = import_graph()
    library = {module for module in graph if not is_harness(module)}
    arrows = sorted(f"{module} -> {target}" for module in library for target in graph[module] if is_harness(target))
    assert arrows == []
    assert SHIMS <= library and all(
        not graph[shim] - {"sb3_drag.moved"} for shim in SHIMS
    )  # a shim imports only the forwarder


def test_the_check_sees_an_arrow_into_the_harness() -> None:
    visitor = Imports("sb3_drag.buffer", False, {"sb3_drag.zoo.results", "sb3_drag.files"})
    visitor.visit(ast.parse("def f():\n    from sb3_drag.zoo import results\n"))
    assert visitor.found == {"sb3_drag.zoo.results"} and is_harness("sb3_drag.zoo.results")
    assert not is_harness("sb3_drag.zookeeper")


@pytest.mark.parametrize("shim", sorted(SHIMS))
def test_the_old_commands_run_the_harness(shim: str) -> None:
    """``python -m sb3_drag.plots`` (``.sweep``, ``.check``) still runs its command: the same help as the new module's."""
    old, new = (
        subprocess.run([sys.executable, "-m", name, "--help"], capture_output=True, text=True)
        for name in (shim, shim.replace("sb3_drag.", "sb3_drag.zoo."))
    )
    assert old.returncode == new.returncode == 0 and old.stdout == new.stdout and "usage" in old.stdout


def test_an_old_import_warns_and_names_the_new_one() -> None:
    import sb3_drag.plots
    from sb3_drag.zoo import plots

    with pytest.warns(
        DeprecationWarning, match="sb3_drag.plots moved to sb3_drag.zoo.plots: import main from sb3_drag.zoo.plots"
    ):
        assert sb3_drag.plots.main is plots.main
    with pytest.raises(AttributeError, match="module 'sb3_drag.plots' has no attribute 'nothing'"):
        sb3_drag.plots.nothing  # noqa: B018
