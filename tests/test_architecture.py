"""The house's arrows: layers import downwards only, no cycles (lazy imports included)."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("sim", "planner", "controllers")
#: the layer of each package; a module imports its own package or lower layers only
LAYERS = {
    "planner": 0,
    "controllers": 0.5,  # may use planner's types; planner never imports controllers
    "sim.config": 1,
    "sim.world": 2,
    "sim.mapbuild": 3,
    "sim.run.pool": 2.9,  # where batch work runs: knows nothing of runs
    "sim.run": 3,
    "sim.batch": 4.5,  # a node search scores sim.study's cost; the study never batches
    "sim.batch.sweep": 4.5,
    "sim.batch.search": 4.6,  # a search's trials are a sweep's runs
    "sim.study": 4,
    "sim.report": 5,
    "sim.ecosystem": 6,
    "sim.ecosystem.commonroad": 6.5,  # on the ecosystem's own output and source modules
    "sim.ecosystem.sbft": 6.5,
    "sim.ecosystem.sbft.code_pipeline": 6.6,  # the API a generator imports, on sbft's parts
    "sim.cli": 7,
    "sim": 7,
}


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _package(module: str) -> str:
    best = max((p for p in LAYERS if module == p or module.startswith(p + ".")), key=len)
    return best


def _imports(path: Path) -> list[tuple[str, int, bool]]:
    """(imported module, line, at module level) of every import of ours in a file."""
    tree = ast.parse(path.read_text())
    top = {id(n) for n in tree.body}
    found = []
    for node in ast.walk(tree):
        names: list[str] = []
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names = [node.module]
            names += [f"{node.module}.{a.name}" for a in node.names]
        for name in names:
            if name.split(".")[0] in PACKAGES:
                found.append((name, node.lineno, id(node) in top))
    return found


MODULES = {_module_name(p): p for pkg in PACKAGES for p in sorted((ROOT / pkg).rglob("*.py"))}


def _resolve(name: str) -> str | None:
    """The module of ours an imported name refers to (``from a import b``: a.b or a)."""
    while name and name not in MODULES:
        name = name.rpartition(".")[0]
    return name or None


GRAPH = {
    m: {r for name, _, _ in _imports(p) if (r := _resolve(name)) and r != m}
    for m, p in MODULES.items()
}


@pytest.mark.parametrize("module", sorted(MODULES))
def test_imports_run_downwards(module: str) -> None:
    here = _package(module)
    for name, line, _ in _imports(MODULES[module]):
        target = _resolve(name)
        if target is None:
            continue
        there = _package(target)
        if there == here:
            continue
        assert LAYERS[there] < LAYERS[here], (
            f"{MODULES[module].relative_to(ROOT)}:{line} imports {target} "
            f"(layer {there} is not below {here})"
        )


def test_planner_and_controllers_never_import_sim() -> None:
    for module, deps in GRAPH.items():
        if module.split(".")[0] in ("planner", "controllers"):
            assert not [d for d in deps if d.split(".")[0] == "sim"], module


def test_no_import_cycles() -> None:
    state: dict[str, int] = {}

    def visit(m: str, stack: list[str]) -> None:
        state[m] = 1
        for d in sorted(GRAPH[m]):
            if state.get(d) == 1:
                cycle = [*stack[stack.index(d) :], d] if d in stack else [m, d]
                raise AssertionError("import cycle: " + " -> ".join(cycle))
            if d not in state:
                visit(d, [*stack, d])
        state[m] = 2

    for m in sorted(GRAPH):
        if m not in state:
            visit(m, [m])


def test_metrics_are_pure_functions_of_a_result_and_a_road() -> None:
    assert "sim.run.loop" not in GRAPH["sim.run.metrics"]
    assert "sim.run.runner" not in GRAPH["sim.run.metrics"]


LIGHT = {"planner.errors", "planner.defaults", "sim.config.errors", "sim.mapbuild.recipe"}


def test_the_command_line_imports_nothing_heavy_at_start() -> None:
    """Each module of the command line imports, at its top, only its siblings and light
    modules (errors, defaults); building the parser loads no numpy, pydantic or numba."""
    import subprocess
    import sys

    cli = [m for m in MODULES if m == "sim.cli" or m.startswith("sim.cli.")]
    assert len(cli) >= 5  # the package and its command groups
    for module in cli:
        top = {_resolve(n) for n, _, at_top in _imports(MODULES[module]) if at_top}
        assert {m for m in top if not m.startswith("sim.cli")} <= LIGHT, module
    code = (
        "import sys, sim.cli\n"
        "sim.cli.build_parser()\n"
        "print(sorted(m for m in ('numpy', 'pydantic', 'numba', 'scipy', 'pandas') "
        "if m in sys.modules))"
    )
    done = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "[]"


def test_every_sub_package_says_what_it_may_import() -> None:
    for pkg in (p for p in LAYERS if p.startswith("sim.") and p != "sim.cli"):
        doc = ast.get_docstring(ast.parse(MODULES[pkg].read_text())) or ""
        assert "May import" in doc, pkg


def test_matplotlib_and_libsumo_stay_in_their_modules() -> None:
    for module, path in MODULES.items():
        text = path.read_text()
        for lib, allowed in (("matplotlib", "sim.report"), ("libsumo", "sim.world.traffic")):
            if f"import {lib}" in text:
                assert module.startswith(allowed), f"{module} imports {lib}"


def test_layers_cover_every_package() -> None:
    packages = {_module_name(p.parent) for p in (ROOT / "sim").rglob("__init__.py")}
    assert packages <= set(LAYERS)


MAX_FUNCTION_LINES = 100
MAX_MODULE_LINES = 700


def test_no_function_over_100_lines_and_no_module_over_700() -> None:
    """Every function (``def`` to its last line, decorators excluded) is at most 100 lines
    and every module at most 700: a longer one is split into stages."""
    long: list[str] = []
    for pkg in PACKAGES:
        for path in sorted((ROOT / pkg).rglob("*.py")):
            text = path.read_text()
            where = path.relative_to(ROOT)
            lines = len(text.splitlines())
            if lines > MAX_MODULE_LINES:
                long.append(f"{where}: module of {lines} lines (at most {MAX_MODULE_LINES})")
            for node in ast.walk(ast.parse(text)):
                if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                    size = (node.end_lineno or node.lineno) - node.lineno + 1
                    if size > MAX_FUNCTION_LINES:
                        long.append(
                            f"{where}:{node.lineno} {node.name}: {size} lines "
                            f"(at most {MAX_FUNCTION_LINES})"
                        )
    assert not long, "split these into stages:\n" + "\n".join(long)
