"""The documentation's promises that need no Sphinx build: every public name has a docstring,
docstrings of functions that take physical values state their units, the command-line reference
names every option, the results pages are what their generator makes of their JSON, README is
short and holds no measurements."""

from __future__ import annotations

import argparse
import ast
import importlib
import inspect
import re
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
DOCS = ROOT / "docs"
sys.path[:0] = [str(DOCS / "_ext"), str(DOCS), str(ROOT / "scripts")]

import api_pages  # noqa: E402
import cli_text  # noqa: E402
import generate  # noqa: E402

UNITS = {
    # parameter names like these take values in these units; the docstring must name one of them
    r"speed|velocity|xdot": (r"m/s",),
    r"radius|height|length|noise|step_down|clearance|distance": (r"\bm\b", r"metre", r"m/s"),
    r"mass": (r"\bkg\b",),
    r"^(t|time|duration|seconds|period|timeout|t_end|t_max)$|_time$": (r"\bs\b", r"second"),
    r"^(tol|tolerance)$": (r"relative", r"absolute", r"solve_ivp", r"residual", r"\|", r"norm", r"own unit"),
    # rtol and atol are solve_ivp's relative and absolute tolerances everywhere (hopper_pin.settings)
    r"stiffness": (r"Nm", r"N/m", r"registry", r"by law"),
    r"angle": (r"\brad\b",),
    r"^energy$|energy_change|_loss$": (r"\bJ\b",),
}
"""Parameter-name patterns of physical values and the unit words one of which the docstring must hold."""


def _public() -> list[tuple[str, str, object]]:
    found = []
    for module in (*api_pages.SUBPACKAGES, *api_pages.OTHER_MODULES):
        package = importlib.import_module(f"hopper_pin.{module}")
        found += [(module, name, getattr(package, name)) for name in package.__all__]
    return found


def _own_doc(obj) -> str:
    """The object's own docstring: not inherited, not a dataclass's generated signature."""
    doc = obj.__dict__.get("__doc__") if inspect.isclass(obj) else obj.__doc__
    if not doc or (inspect.isclass(obj) and doc.startswith(f"{obj.__name__}(")):
        return ""
    return doc


def _attribute_docs(module: str) -> set[str]:
    """Names assigned at the top of any module of ``hopper_pin.<module>`` whose group of
    assignments is followed by a string (an attribute docstring, as Sphinx reads them)."""
    folder = ROOT / "hopper_pin" / module
    paths = sorted(folder.rglob("*.py")) if folder.is_dir() else [folder.with_suffix(".py")]
    documented = set()
    for path in paths:
        group: list[str] = []
        for node in ast.parse(path.read_text()).body:
            if isinstance(node, (ast.Assign, ast.AnnAssign)):
                targets = node.targets if isinstance(node, ast.Assign) else [node.target]
                for t in targets:
                    group += [e.id for e in ast.walk(t) if isinstance(e, ast.Name)]
                continue
            if (
                isinstance(node, ast.Expr)
                and isinstance(node.value, ast.Constant)
                and isinstance(node.value.value, str)
            ):
                documented.update(group)
            group = []
    return documented


def test_every_public_name_has_a_docstring():
    missing = []
    for module, name, obj in _public():
        if inspect.isclass(obj) or inspect.isroutine(obj):
            ok = bool(_own_doc(obj).strip())
        else:
            ok = name in _attribute_docs(module)
        if not ok:
            missing.append(f"hopper_pin.{module}.{name}")
    assert not missing, missing


def _parameters(obj) -> list[str]:
    target = obj.__init__ if inspect.isclass(obj) and "__init__" in obj.__dict__ else obj
    try:
        return [p for p in inspect.signature(target).parameters if p not in ("self", "cls")]
    except (TypeError, ValueError):
        return []


def _docs_of(obj) -> str:
    """The docstrings that document ``obj``'s parameters: its own, its ``__init__``'s and its
    module's (where a module states the units of all its functions once)."""
    doc = _own_doc(obj)
    if inspect.isclass(obj) and "__init__" in obj.__dict__:
        doc += "\n" + (obj.__dict__["__init__"].__doc__ or "")
    module = inspect.getmodule(obj)
    if module is not None and module.__name__.startswith("hopper_pin"):
        doc += "\n" + (inspect.getdoc(module) or "")
    return doc


def test_docstrings_of_physical_parameters_state_units():
    flagged = []
    for module, name, obj in _public():
        if not (inspect.isclass(obj) or inspect.isfunction(obj)):
            continue
        doc = _docs_of(obj)
        for param in _parameters(obj):
            for pattern, units in UNITS.items():
                if re.search(pattern, param) and not any(re.search(u, doc) for u in units):
                    flagged.append(f"hopper_pin.{module}.{name}({param}): no unit among {units}")
    assert not flagged, "\n".join(flagged)


def test_the_unit_check_flags_a_docstring_without_units():
    def bare(speed, radius):
        """Something at a speed with a radius."""

    doc = _docs_of(bare)
    misses = [p for p in _parameters(bare) for pat, units in UNITS.items() if re.search(pat, p)
              and not any(re.search(u, doc) for u in units)]  # fmt: skip
    assert misses == ["speed", "radius"]


def _options(parser: argparse.ArgumentParser) -> set[str]:
    return {o for a in parser._actions for o in a.option_strings}


def test_the_cli_reference_names_every_option_of_every_subcommand():
    from hopper_pin.cli.command import COMMANDS, parser

    p = parser()
    text = "\n".join(cli_text.rst(p))
    subs = cli_text.subcommands(p)
    assert set(subs) == set(COMMANDS)
    missing = [
        f"hopper {name} {option}"
        for name, sub in subs.items()
        for option in _options(sub)
        if f"``{option}" not in text and f", {option}" not in text
    ]
    assert not missing, missing
    for name in subs:
        assert f"hopper {name}\n" in text


def test_every_results_page_is_what_its_json_makes():
    stale = [page for page, text in generate.pages().items() if (generate.RESULTS / page).read_text() != text]
    assert not stale, f"run python docs/generate.py: {stale}"


def test_a_results_page_changes_with_its_json(tmp_path):
    data = generate.load("reproduction")
    data["rows"][0]["z"] = 1234.5
    assert "1234" in generate.reproduction(data) and "1234" not in generate.reproduction(
        generate.load("reproduction")
    )


README = (ROOT / "README.md").read_text()


def test_readme_is_short():
    assert len(README.splitlines()) <= 150


@pytest.mark.parametrize("source", ["README.md", "hopper_pin"])
def test_no_measurements_in_readme_or_docstrings(source):
    """Timings and dates live on the generated results pages, not in README or docstrings."""
    measure = re.compile(
        r"\b(about|takes|took|in)\s+[\d.]+\s*(ms|us|µs|s|seconds|min|minutes)\b|\b20\d\d-\d\d-\d\d\b"
    )
    paths = [ROOT / source] if source.endswith(".md") else sorted((ROOT / source).rglob("*.py"))
    found = []
    for path in paths:
        text = path.read_text()
        chunks = [text] if path.suffix == ".md" else [
            n.value.value for n in ast.walk(ast.parse(text))
            if isinstance(n, ast.Expr) and isinstance(n.value, ast.Constant) and isinstance(n.value.value, str)
        ]  # fmt: skip
        found += [f"{path.relative_to(ROOT)}: {m.group(0)}" for c in chunks for m in measure.finditer(c)]
    assert not found, found
