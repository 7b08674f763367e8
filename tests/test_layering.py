"""The house's rules (CONTRIBUTING.md, "Layout"), checked on the source's own imports, those
inside functions included:

1. Layers: models, then analysis (plain data into results, no simulator), then sim
   (running MuJoCo), then the command line (sim/cli/) on top, imported by nothing.
2. Inside the layers, packages by capability in a fixed order (PACKAGES): a module
   imports modules of its own package and of packages before it, never of one at its
   own rank or after it.
3. No import circle between modules.
4. No package over MAX_LINES lines or MAX_MODULES modules (sim/cli/commands, one module
   per subcommand named after it, is exempt from the module count).

`python -m tests.test_layering` prints the package graph and any circle.
"""

import ast
from pathlib import Path
import sys

import pytest

from tests.paths import ROOT

TOPS = ("models", "analysis", "sim")
# package (or top-level module) -> rank; a module may import those of lower rank and its own package
PACKAGES = {
    "models": 0,  # the foundation modules: errors, units, se3, mjcf_defaults, run_limits
    "models.files": 1,
    "models.anatomy": 2, "models.endoscope": 2,
    "models.sheath": 3, "models.planning": 3, "models.ct": 3, "models.collision": 3,
    "models.scene": 4, "models.study": 4,  # top-level modules that compose the packages
    "analysis": 5,
    "analysis.report": 6,
    "sim": 7,  # its __init__: a docstring
    "sim.scene": 8,
    "sim.physics": 9,
    "sim.render": 10,
    "sim.review": 11,
    "sim.coverage": 12,
    "sim.planning": 13, "sim.studies": 13,
    "sim.bench": 14,
    "sim.cli": 15,
}
MAX_LINES, MAX_MODULES = 2_000, 12
COUNT_EXEMPT = ("sim.cli.commands",)


def module_name(path: Path, root: Path = ROOT) -> str:
    parts = list(path.relative_to(root).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return "larynx_sim." + ".".join(parts)


def source_modules(root: Path = ROOT) -> dict[str, Path]:
    return {module_name(p, root): p for top in TOPS for p in sorted((root / top).rglob("*.py"))}


def imported_names(path: Path) -> set[str]:
    """Every dotted name an import statement of `path` names: the module, and for
    `from M import N` also M.N (N may be a module)."""
    names = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            names |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            assert node.level == 0, f"{path}: relative import"
            names.add(node.module)
            names |= {f"{node.module}.{a.name}" for a in node.names}
    return names


def import_graph(modules: dict[str, Path]) -> dict[str, set[str]]:
    """Module -> the modules of ours it imports: `import M` and `from M import f` import M
    (a package's __init__ where M is a package), `from P import m` the module P.m."""
    graph = {}
    for name, path in modules.items():
        targets = set()
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Import):
                targets |= {a.name for a in node.names}
            elif isinstance(node, ast.ImportFrom):
                for alias in node.names:
                    sub = f"{node.module}.{alias.name}"
                    targets.add(sub if sub in modules else node.module)
        graph[name] = {t for t in targets if t in modules} - {name}
    return graph


def package_of(module: str) -> str:
    """The PACKAGES entry a module belongs to: the longest that is its prefix."""
    short = module.removeprefix("larynx_sim.")
    best = max((p for p in PACKAGES if short == p or short.startswith(p + ".")), key=len, default=None)
    if best is None:
        raise AssertionError(f"{module} belongs to no package of PACKAGES: add it there")
    return best


def layer_violations(graph: dict[str, set[str]]) -> list[str]:
    out = []
    for module, targets in sorted(graph.items()):
        own = package_of(module)
        for target in sorted(targets):
            theirs = package_of(target)
            if theirs != own and PACKAGES[theirs] >= PACKAGES[own]:
                out.append(f"{module} ({own}, rank {PACKAGES[own]}) imports {target} ({theirs}, rank "
                           f"{PACKAGES[theirs]})")
    return out


def circles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan), each sorted."""
    index, low, stack, on_stack, found = {}, {}, [], set(), []
    counter = [0]

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph.get(v, ())):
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
                found.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return found


def package_sizes(root: Path = ROOT) -> dict[str, tuple[int, int]]:
    """Package folder (dotted, without larynx_sim) -> (modules besides __init__, lines)."""
    sizes = {}
    for top in TOPS:
        for init in sorted((root / top).rglob("__init__.py")):
            folder = init.parent
            files = sorted(folder.glob("*.py"))
            lines = sum(len(f.read_text(encoding="utf-8").splitlines()) for f in files)
            sizes[module_name(init, root).removeprefix("larynx_sim.")] = (len(files) - 1, lines)
    return sizes


MODULES = source_modules()
GRAPH = import_graph(MODULES)


def test_no_import_runs_back_up_a_layer_or_a_package():
    assert layer_violations(GRAPH) == []


def test_no_import_circle():
    assert circles(GRAPH) == []


def test_the_command_line_is_imported_by_nothing():
    users = {m for m, targets in GRAPH.items() for t in targets
             if package_of(t) == "sim.cli" and package_of(m) != "sim.cli"}
    assert users == set()


def test_every_module_belongs_to_a_package_of_the_order():
    for module in MODULES:
        package_of(module)


@pytest.mark.parametrize("package", sorted(package_sizes()))
def test_no_package_outgrows_its_room(package):
    modules, lines = package_sizes()[package]
    assert lines <= MAX_LINES, f"{package}: {lines} lines (at most {MAX_LINES}): split it by capability"
    if package not in COUNT_EXEMPT:
        assert modules <= MAX_MODULES, f"{package}: {modules} modules (at most {MAX_MODULES})"


def test_bare_top_level_names_are_not_imported():
    for module, path in MODULES.items():
        for name in imported_names(path):
            assert name.split(".")[0] not in TOPS, f"{module} imports {name}"


def _tree(tmp_path: Path, files: dict[str, str]) -> dict[str, set[str]]:
    for rel, text in files.items():
        (tmp_path / rel).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / rel).write_text(text, encoding="utf-8")
    return import_graph(source_modules(tmp_path))


def test_the_rules_catch_a_circle_and_an_upward_import(tmp_path):
    graph = _tree(tmp_path, {
        "models/__init__.py": "",
        "models/errors.py": "",
        "sim/__init__.py": "",
        "sim/scene/__init__.py": "",
        "sim/scene/builder.py": "from larynx_sim.sim.coverage.run import CoverageJob\n",  # up a package
        "sim/coverage/__init__.py": "",
        "sim/coverage/run.py": "def f():\n    from larynx_sim.sim.coverage.batch import g\n",
        "sim/coverage/batch.py": "from larynx_sim.sim.coverage.run import f\n",  # a circle
        "analysis/__init__.py": "from larynx_sim.sim.scene import builder\n",  # up a layer
    })
    assert circles(graph) == [["larynx_sim.sim.coverage.batch", "larynx_sim.sim.coverage.run"]]
    assert [line.split(" ")[0] for line in layer_violations(graph)] == ["larynx_sim.analysis",
                                                                         "larynx_sim.sim.scene.builder"]


def test_a_package_import_of_a_name_reaches_its_init_and_a_module_import_does_not(tmp_path):
    graph = _tree(tmp_path, {
        "sim/__init__.py": "",
        "sim/coverage/__init__.py": "from larynx_sim.sim.coverage.run import Job\n",
        "sim/coverage/run.py": "Job = 1\n",
        "sim/studies/__init__.py": "",
        "sim/studies/a.py": "from larynx_sim.sim.coverage import Job\n",
        "sim/studies/b.py": "from larynx_sim.sim.coverage import run\n",
    })
    assert graph["larynx_sim.sim.studies.a"] == {"larynx_sim.sim.coverage"}
    assert graph["larynx_sim.sim.studies.b"] == {"larynx_sim.sim.coverage.run"}


def print_graph(graph: dict[str, set[str]] = GRAPH) -> None:
    """The package graph, lowest rank first, with each package's size; then any circle."""
    sizes = package_sizes()
    edges: dict[str, set[str]] = {}
    for module, targets in graph.items():
        for target in targets:
            if package_of(target) != package_of(module):
                edges.setdefault(package_of(module), set()).add(package_of(target))
    for package in sorted(PACKAGES, key=lambda p: (PACKAGES[p], p)):
        path = MODULES.get("larynx_sim." + package)
        modules, lines = sizes.get(package) or (1, len(path.read_text(encoding="utf-8").splitlines()))
        below = ", ".join(sorted(edges.get(package, ()), key=lambda p: (PACKAGES[p], p))) or "-"
        print(f"{PACKAGES[package]:2d} {package:18s} {modules:3d} modules {lines:5d} lines  imports {below}")
    for folder in sorted(set(sizes) - set(PACKAGES)):
        modules, lines = sizes[folder]
        print(f"   {folder:18s} {modules:3d} modules {lines:5d} lines  (inside {package_of(folder)})")
    for circle in circles(graph):
        print("circle:", " -> ".join(circle))


if __name__ == "__main__":
    print_graph()
    sys.exit(1 if circles(GRAPH) or layer_violations(GRAPH) else 0)
