"""The package's modules import one way: no cycle among them, and no script imports another script.

The import graph is read from the source with ``ast``: every ``import`` and ``from ... import`` counts, at module
level or inside a function (a lazy import that closes a cycle is still a cycle); only ``if TYPE_CHECKING:`` blocks
are left out, since they never run. ``from package import name`` counts as an import of ``package.name`` where that
is a module, else of ``package`` itself.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("redundant_avoid_env", "agents")


def module_files(root: Path = ROOT) -> dict[str, Path]:
    """Dotted module name -> file, for every module of the packages (``pkg.__init__`` as ``pkg``)."""
    modules: dict[str, Path] = {}
    for package in PACKAGES:
        for path in sorted((root / package).rglob("*.py")):
            parts = path.relative_to(root).with_suffix("").parts
            if parts[-1] == "__init__":
                parts = parts[:-1]
            modules[".".join(parts)] = path
    return modules


def _is_type_checking(node: ast.If) -> bool:
    test = node.test
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING")


def _import_nodes(tree: ast.AST, type_checking: bool = False) -> list[ast.Import | ast.ImportFrom]:
    """The import statements of ``tree``; those under ``if TYPE_CHECKING:`` only if ``type_checking``."""
    found: list[ast.Import | ast.ImportFrom] = []
    stack = [tree]
    while stack:
        node = stack.pop()
        if isinstance(node, ast.If) and _is_type_checking(node) and not type_checking:
            stack.extend(node.orelse)
            continue
        if isinstance(node, (ast.Import, ast.ImportFrom)):
            found.append(node)
        stack.extend(ast.iter_child_nodes(node))
    return found


def imported_modules(name: str, path: Path, modules: dict[str, Path], type_checking: bool = False) -> set[str]:
    """The package modules that module ``name`` (its source at ``path``) imports anywhere in its body (also under
    ``if TYPE_CHECKING:`` if ``type_checking``)."""
    package = name.split(".") if path.name == "__init__.py" else name.split(".")[:-1]
    out: set[str] = set()
    for node in _import_nodes(ast.parse(path.read_text(encoding="utf-8")), type_checking):
        if isinstance(node, ast.Import):
            for alias in node.names:
                target = alias.name
                while target and target not in modules:
                    target = target.rpartition(".")[0]
                if target:
                    out.add(target)
            continue
        if node.level:
            base = package[: len(package) - node.level + 1]
            source = ".".join(base + ([node.module] if node.module else []))
        else:
            source = node.module or ""
        for alias in node.names:
            if f"{source}.{alias.name}" in modules:
                out.add(f"{source}.{alias.name}")
            elif source in modules:
                out.add(source)
    out.discard(name)
    return out


def import_graph(root: Path = ROOT, type_checking: bool = False) -> dict[str, set[str]]:
    modules = module_files(root)
    return {name: imported_modules(name, path, modules, type_checking) for name, path in modules.items()}


def import_cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan), each sorted."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    cycles: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph[v]):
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
                cycles.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return cycles


def test_no_import_cycle_among_the_package_modules() -> None:
    graph = import_graph()
    assert len(graph) > 30 and graph["redundant_avoid_env.env"], "the graph was not read"
    cycles = import_cycles(graph)
    described = ["; ".join(f"{m} -> {sorted(graph[m] & set(c))}" for m in c) for c in cycles]
    assert not cycles, "import cycles (lazy imports count):\n" + "\n".join(described)


def test_the_env_package_has_no_cycle_even_counting_type_checking_imports() -> None:
    """Annotations too follow the layers (config -> observation, task; never back): a module below names what it
    reads from above by a Protocol (e.g. ``observation.LayoutSettings``), not by importing it."""
    graph = {m: {t for t in targets if t.startswith("redundant_avoid_env")}
             for m, targets in import_graph(type_checking=True).items() if m.startswith("redundant_avoid_env")}
    assert "redundant_avoid_env.config" not in graph["redundant_avoid_env.observation"]
    cycles = import_cycles(graph)
    assert not cycles, "import cycles (TYPE_CHECKING counted):\n" + "\n".join("; ".join(c) for c in cycles)


def test_the_env_package_imports_nothing_of_agents() -> None:
    """``redundant_avoid_env`` is the layer below ``agents``: an env user needs no policy, training or CLI code."""
    graph = import_graph()
    upward = {m: sorted(t for t in targets if t.split(".")[0] == "agents")
              for m, targets in graph.items() if m.split(".")[0] == "redundant_avoid_env"}
    assert not {m: t for m, t in upward.items() if t}


#: The layers of ``agents``, top first: a module imports only from its own layer and the ones below it (then
#: ``redundant_avoid_env``, below them all). ``agents/__init__.py`` re-exports from the layers and sits above.
AGENT_LAYERS = ("agents.cli", "agents.training", "agents.evaluation", "agents.policies")


def layer_of(module: str) -> int | None:
    """The index of ``module``'s layer in :data:`AGENT_LAYERS` (``len`` for the env package, None for others)."""
    if module.split(".")[0] == "redundant_avoid_env":
        return len(AGENT_LAYERS)
    for index, layer in enumerate(AGENT_LAYERS):
        if module == layer or module.startswith(layer + "."):
            return index
    return None


def upward_imports(graph: dict[str, set[str]]) -> list[str]:
    """``importer -> imported`` arrows that run from a lower layer to a higher one."""
    arrows = []
    for module, targets in sorted(graph.items()):
        low = layer_of(module)
        if low is None:
            continue
        arrows += [f"{module} -> {t}" for t in sorted(targets) if (high := layer_of(t)) is not None and high < low]
    return arrows


def test_every_agents_module_is_in_a_layer() -> None:
    graph = import_graph()
    loose = [m for m in graph if m.split(".")[0] == "agents" and m != "agents" and layer_of(m) is None]
    assert not loose, f"agents modules outside {AGENT_LAYERS}: {loose}"
    assert all(any(m.startswith(layer) for m in graph) for layer in AGENT_LAYERS)


def test_the_agents_layers_import_downward_only() -> None:
    """cli -> training -> evaluation -> policies -> redundant_avoid_env: no arrow runs back up (lazy imports count)."""
    arrows = upward_imports(import_graph())
    assert not arrows, "imports against the layer order:\n" + "\n".join(arrows)


def test_the_layer_check_sees_an_upward_import() -> None:
    graph = {"agents.policies.x": {"agents.evaluation.harness"}, "agents.evaluation.harness": {"agents.policies.x"},
             "redundant_avoid_env.env": {"agents.cli"}}
    assert upward_imports(graph) == ["agents.policies.x -> agents.evaluation.harness",
                                     "redundant_avoid_env.env -> agents.cli"]


def test_the_cycle_finder_sees_lazy_and_relative_imports(tmp_path: Path) -> None:
    """A cycle closed by a function-level relative import is found; one closed under TYPE_CHECKING is not."""
    package = tmp_path / "agents"
    package.mkdir()
    (tmp_path / "redundant_avoid_env").mkdir()
    (package / "__init__.py").write_text("")
    (package / "a.py").write_text("from agents.b import x\n")
    (package / "b.py").write_text("x = 1\ndef f():\n    from .a import y\n")
    (package / "c.py").write_text("from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    from .a import y\n")
    (package / "d.py").write_text("import agents.c\n")
    graph = import_graph(tmp_path)
    assert import_cycles(graph) == [["agents.a", "agents.b"]]
    assert graph["agents.c"] == set() and graph["agents.d"] == {"agents.c"}
    assert import_graph(tmp_path, type_checking=True)["agents.c"] == {"agents.a"}


@pytest.mark.parametrize("script", sorted((ROOT / "scripts").glob("*.py")), ids=lambda p: p.name)
def test_a_script_imports_no_other_script(script: Path) -> None:
    others = {p.stem for p in (ROOT / "scripts").glob("*.py")} - {script.stem}
    tree = ast.parse(script.read_text(encoding="utf-8"))
    names = {alias.name.split(".")[0] for node in _import_nodes(tree) if isinstance(node, ast.Import)
             for alias in node.names}
    names |= {(node.module or "").split(".")[0] for node in _import_nodes(tree)
              if isinstance(node, ast.ImportFrom) and not node.level}
    assert not names & others, f"{script.name} imports the scripts {sorted(names & others)}"
    assert "sys.path" not in script.read_text(encoding="utf-8"), \
        f"{script.name} edits sys.path (the package is installed)"


def test_every_script_is_a_short_front_end() -> None:
    """Scripts are argparse front ends over the library (issue 9: each under ~150 lines)."""
    scripts = Path(__file__).resolve().parents[1] / "scripts"
    lengths = {p.name: len(p.read_text().splitlines()) for p in scripts.glob("*.py")}
    assert lengths and all(n <= 150 for n in lengths.values()), {k: n for k, n in lengths.items() if n > 150}
