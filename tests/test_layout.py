"""The layout: no import cycles in the packages (imports inside functions count too), so each
module can be read after the ones it imports."""

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("kinetic", "particles", "validation")


def module_name(path: Path) -> str:
    parts = path.relative_to(ROOT).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def imports_of(path: Path, modules: set[str]) -> set[str]:
    """The project modules that ``path`` imports anywhere in its body."""
    name = module_name(path)
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")
                anchor = anchor[:len(anchor) - node.level + 1]
                base = ".".join(anchor + ([base] if base else []))
            targets = [base] + [f"{base}.{a.name}" for a in node.names]
        else:
            continue
        for target in targets:
            # the deepest project module the target names (a package's name is its __init__)
            while target and target not in modules:
                target = target.rpartition(".")[0]
            if target and target != name:
                found.add(target)
    return found


def import_graph() -> dict[str, set[str]]:
    files = [p for pkg in PACKAGES for p in (ROOT / pkg).rglob("*.py")]
    modules = {module_name(p) for p in files}
    return {module_name(p): imports_of(p, modules) for p in files}


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components with more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    out: list[list[str]] = []
    counter = [0]

    def visit(v: str) -> None:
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
            comp = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def test_the_cycle_finder_finds_a_cycle():
    assert cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert cycles({"a": {"b"}, "b": set()}) == []


@pytest.mark.parametrize("package", PACKAGES)
def test_no_import_cycles(package):
    graph = import_graph()
    found = [c for c in cycles(graph) if any(m.split(".")[0] == package for m in c)]
    assert found == [], found


def test_kinetic_and_particles_never_import_each_other():
    graph = import_graph()
    for name, deps in graph.items():
        top = name.split(".")[0]
        other = {"kinetic": "particles", "particles": "kinetic"}.get(top)
        if other:
            assert not any(d.split(".")[0] == other for d in deps), (name, deps)


#: a module is read in one sitting
MAX_MODULE_LINES = 800


def test_no_module_is_over_800_lines():
    long = {str(p.relative_to(ROOT)): n for pkg in PACKAGES + ("tests",)
            for p in (ROOT / pkg).rglob("*.py")
            if (n := len(p.read_text().splitlines())) > MAX_MODULE_LINES}
    assert long == {}


#: the parts of ``kinetic`` in the order they build on each other (docs/layout.md): the shared
#: discretisation (the top-level modules and the kernels), the homogeneous equation, phase
#: space, linear modes and the isotropic equation in d = 2, 3 (independent of each other; the
#: isotropic time stepping reuses the homogeneous step), fluctuations, files, the interface
KINETIC_RANKS = {"base": 0, "homogeneous": 1, "spatial": 2, "linear": 2, "isotropic": 2,
                 "fluctuations": 3, "io": 4, "interface": 5}


def kinetic_part(module: str) -> str:
    parts = module.split(".")
    if module in ("kinetic", "kinetic.cli", "kinetic.cli_isotropic", "kinetic.cli_common",
                  "kinetic.__main__"):
        return "interface"
    if len(parts) > 2 and parts[1] in KINETIC_RANKS:
        return parts[1]
    return "base"


def test_kinetic_parts_build_on_each_other_in_one_direction():
    """A part imports only itself and parts below it, so the folder tree reads bottom-up."""
    graph = import_graph()
    wrong = []
    for name, deps in graph.items():
        if name.split(".")[0] != "kinetic":
            continue
        part = kinetic_part(name)
        for dep in deps:
            if dep.split(".")[0] != "kinetic":
                continue
            other = kinetic_part(dep)
            if other != part and KINETIC_RANKS[other] >= KINETIC_RANKS[part]:
                wrong.append((name, dep))
    assert wrong == []
    assert {kinetic_part(m) for m in graph if m.startswith("kinetic")} == set(KINETIC_RANKS)
