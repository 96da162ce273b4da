"""The shape of the package that import-linter cannot see: no private name used across modules,
no import of the package inside a function outside the command line's lazy loading, small
modules and functions, no import cycles, and a ``hopper --help`` that loads none of the library."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PACKAGE = ROOT / "hopper_pin"
MAX_MODULE_LINES = 500
MAX_FUNCTION_LINES = 80
REFERENCES = {"hopper_pin.model.paper_tables", "hopper_pin.dynamics.closed_form_reference"}
"""Modules that are references for the tests and scripts (the paper's tables, the hand-derived
dynamics), public as modules."""
OPTIONAL = {"casadi", "cmeel", "distributed", "plotly", "pyarrow", "xacro"}
"""What the library may import where it is first needed: optional dependencies, and xacro (it runs
only for a ``.urdf.xacro`` file)."""


def _sources(*folders: Path) -> list[Path]:
    return sorted(p for folder in folders for p in folder.rglob("*.py"))


def _module(path: Path) -> str:
    return ".".join(path.relative_to(ROOT).with_suffix("").parts).removesuffix(".__init__")


def _internal_imports(tree: ast.AST):
    """``(node, imported module, names)`` of every ``from hopper_pin... import`` in ``tree``."""
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("hopper_pin"):
            yield node, node.module, [a.name for a in node.names]


def test_no_private_name_is_imported_from_another_module():
    found = []
    for path in _sources(PACKAGE, ROOT / "scripts"):
        for node, module, names in _internal_imports(ast.parse(path.read_text())):
            private = [n for n in names if n.startswith("_") and n != "__version__"]
            if private and module != _module(path):
                found.append(f"{path.relative_to(ROOT)}:{node.lineno} {module}: {', '.join(private)}")
    assert not found, found


def test_imports_inside_functions_are_the_command_lines_or_optional_dependencies():
    found = []
    for path in _sources(PACKAGE):
        if _module(path).startswith("hopper_pin.cli"):
            continue
        for func in ast.walk(ast.parse(path.read_text())):
            if not isinstance(func, (ast.FunctionDef, ast.AsyncFunctionDef)):
                continue
            for node in ast.walk(func):
                if isinstance(node, ast.Import):
                    names = [a.name for a in node.names]
                elif isinstance(node, ast.ImportFrom):
                    names = [node.module or ""]
                else:
                    continue
                if any(n.split(".")[0] not in OPTIONAL for n in names):
                    found.append(f"{path.relative_to(ROOT)}:{node.lineno} in {func.name}: {', '.join(names)}")
    assert not found, found


def test_no_module_is_longer_than_500_lines():
    long = {
        str(p.relative_to(ROOT)): n
        for p in _sources(PACKAGE)
        if (n := len(p.read_text().splitlines())) > MAX_MODULE_LINES
    }
    assert not long, long


def test_no_function_is_longer_than_80_lines():
    long = [
        f"{p.relative_to(ROOT)}: {f.name} ({f.end_lineno - f.lineno + 1} lines)"
        for p in _sources(PACKAGE)
        for f in ast.walk(ast.parse(p.read_text()))
        if isinstance(f, (ast.FunctionDef, ast.AsyncFunctionDef))
        and f.end_lineno - f.lineno + 1 > MAX_FUNCTION_LINES
    ]
    assert not long, long


def test_help_loads_none_of_the_library():
    """``hopper --help`` builds every subcommand's parser without Pinocchio, NumPy or SciPy."""
    code = (
        "import sys, contextlib, io\n"
        "from hopper_pin.cli import main\n"
        "with contextlib.redirect_stdout(io.StringIO()):\n"
        "    try:\n"
        "        main(['--help'])\n"
        "    except SystemExit:\n"
        "        pass\n"
        "print(sorted(m for m in ('pinocchio', 'numpy', 'scipy', 'matplotlib') if m in sys.modules))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, check=True)
    assert out.stdout.strip() == "[]", out.stdout + out.stderr


def test_no_import_cycles_among_the_modules():
    """Tarjan's strongly connected components of the module import graph (grimp's, as
    import-linter builds it, imports inside functions included) are all single modules."""
    import grimp

    graph = grimp.build_graph("hopper_pin", exclude_type_checking_imports=True)
    modules = sorted(graph.modules)
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    cycles = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph.find_modules_directly_imported_by(v)):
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

    sys.setrecursionlimit(10_000)
    for v in modules:
        if v not in index:
            visit(v)
    assert not cycles, cycles


def test_the_command_line_and_the_scripts_import_only_public_names():
    """``cli/`` and ``scripts/`` use the library as a user would: names from ``hopper_pin`` or
    from a subpackage's ``__init__`` (its ``__all__``), never from a module inside it (but the
    references, :data:`REFERENCES`)."""
    import importlib

    found = []
    for path in _sources(PACKAGE / "cli", ROOT / "scripts"):
        for node, module, names in _internal_imports(ast.parse(path.read_text())):
            if module.startswith("hopper_pin.cli") or module in REFERENCES:
                continue
            parts = module.split(".")
            top = importlib.import_module(".".join(parts[:2]))
            public = getattr(top, "__all__", None) if hasattr(top, "__path__") else None
            if len(parts) > 2 or (public is not None and any(n not in public for n in names)):
                found.append(f"{path.relative_to(ROOT)}:{node.lineno} {module}: {', '.join(names)}")
    assert not found, found
