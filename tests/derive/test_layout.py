"""The layout of derive/: generic stages that know no model, and no import cycles.

Every import of every module of derive/ is read from its source (module-level and function-local),
so the test holds whatever a run happens to import."""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
DERIVE = ROOT / "derive"
#: the generic stages: they may not import a model (nor the registry)
GENERIC = ("derive.core", "derive.codegen")


def _module_name(path: Path) -> str:
    parts = path.relative_to(ROOT).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _resolve(module: str, path: Path, node: ast.ImportFrom, modules) -> list[str]:
    """The derive modules an ``import from`` imports: each name's submodule if it is one, else
    the module it is taken from."""
    if node.level:
        package = module.split(".") if path.name == "__init__.py" else module.split(".")[:-1]
        base = package[:len(package) - node.level + 1]
        target = ".".join(base + ([node.module] if node.module else []))
    else:
        target = node.module or ""
    if not target.startswith("derive"):
        return []
    return sorted({f"{target}.{a.name}" if f"{target}.{a.name}" in modules else target for a in node.names})


def _imports() -> dict[str, list[tuple[str, bool, int]]]:
    """module -> [(imported derive module, at module level, line)] (only modules that exist)."""
    paths = {_module_name(p): p for p in DERIVE.rglob("*.py")}
    out: dict[str, list[tuple[str, bool, int]]] = {}
    for module, path in paths.items():
        tree = ast.parse(path.read_text(), str(path))
        top = {id(n) for n in tree.body}
        found = []
        for node in ast.walk(tree):
            names: list[str] = []
            if isinstance(node, ast.ImportFrom):
                names = _resolve(module, path, node, paths)
            elif isinstance(node, ast.Import):
                names = [a.name for a in node.names if a.name.startswith("derive")]
            found += [(n, id(node) in top, node.lineno) for n in names if n in paths and n != module]
        out[module] = found
    return out


def test_the_generic_stages_import_no_model():
    bad = [f"{m}:{line} imports {dep}" for m, deps in _imports().items() if m.startswith(GENERIC)
           for dep, _, line in deps if dep.startswith("derive.models")]
    assert not bad, bad


def test_no_import_cycles():
    graph = {m: {d for d, _, _ in deps} for m, deps in _imports().items()}
    state: dict[str, int] = {}
    cycles: list[list[str]] = []

    def visit(m: str, stack: list[str]) -> None:
        state[m] = 1
        for d in sorted(graph.get(m, ())):
            if state.get(d) == 1:
                cycles.append(stack[stack.index(d):] + [d])
            elif d not in state:
                visit(d, stack + [d])
        state[m] = 2

    for m in sorted(graph):
        if m not in state:
            visit(m, [m])
    assert not cycles, cycles


def test_function_local_imports_say_why():
    """An import inside a function carries a comment (on its line or just above) saying why."""
    bad = []
    for path in DERIVE.rglob("*.py"):
        lines = path.read_text().splitlines()
        tree = ast.parse("\n".join(lines), str(path))
        top = {id(n) for n in tree.body}
        for node in ast.walk(tree):
            if isinstance(node, (ast.Import, ast.ImportFrom)) and id(node) not in top:
                if isinstance(node, ast.ImportFrom) and node.module == "__future__":
                    continue
                here = lines[node.lineno - 1]
                above = lines[node.lineno - 2].strip() if node.lineno > 1 else ""
                if "#" not in here and not above.startswith("#"):
                    bad.append(f"{path.relative_to(ROOT)}:{node.lineno}")
    assert not bad, bad


def test_the_registry_is_the_one_list_of_models():
    from derive.models import COMPONENTS, DEFAULT_MODEL, MODELS

    assert DEFAULT_MODEL == next(iter(MODELS)) == "paper"
    assert list(MODELS) == ["paper", "rigid_body", "skid_steer", "mobile_manipulator"]
    assert list(COMPONENTS) == ["al5a"]
    folders = {p.name for p in (DERIVE / "models").iterdir() if (p / "__init__.py").is_file()}
    assert folders == {*MODELS, *COMPONENTS}
