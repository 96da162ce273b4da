"""Every command in README runs: the Python block as written in one namespace, each ``hopper`` and
``sed`` line of the shell blocks in a scratch folder (``hopper view`` with a server in the
``server`` tier), and the install and test commands as ``.ci/run`` runs them."""

from __future__ import annotations

import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
README = (ROOT / "README.md").read_text()
CI = (ROOT / ".ci" / "run").read_text()
SHELL = [
    line
    for block in re.findall(r"```sh\n(.*?)```", README, flags=re.S)
    for line in block.splitlines()
    if line.strip()
]
INSTALL = [line for line in SHELL if line.startswith("python3 -m venv")]
DOCS = [line for line in SHELL if "sphinx-build" in line]
RUN = [line for line in SHELL if line not in INSTALL and line not in DOCS]


def test_readme_python_example_runs(capsys):
    blocks = re.findall(r"```python\n(.*?)```", README, flags=re.S)
    assert blocks
    namespace: dict = {}
    for block in blocks:
        exec(compile(block, "README.md", "exec"), namespace)
    assert namespace["result"].success
    assert namespace["mono"].success and namespace["mono"].parameter_jacobian.shape == (6, 1)
    assert namespace["sim"].message in capsys.readouterr().out


def test_readme_has_the_two_install_commands_and_ci_runs_them():
    """The first verbatim; the second's parts in order (CI installs the test extra over the first)."""
    assert len(INSTALL) == 2
    assert INSTALL[0] in CI
    at = 0
    for part in (p.strip() for p in INSTALL[1].split("&&")):
        found = CI.find(part, at)
        assert found >= 0, f".ci/run does not run {part!r} after the first command"
        at = found + len(part)


def test_readme_docs_command_is_what_ci_runs():
    assert DOCS
    for line in DOCS:
        for part in (p.strip() for p in line.split("&&")):
            assert part.split(" docs ")[0] in CI, part


def _run(line: str, cwd: Path) -> subprocess.CompletedProcess:
    words = shlex.split(line)
    if words[0].endswith("hopper"):
        words = [sys.executable, "-m", "hopper_pin.cli", *words[1:]]
        return subprocess.run(words, cwd=cwd, capture_output=True, text=True, timeout=600)
    return subprocess.run(line, shell=True, cwd=cwd, capture_output=True, text=True, timeout=60)


def _params():
    serves = [line for line in RUN if " view " in line and "--html" not in line]
    return [pytest.param(RUN, id="commands")] + [
        pytest.param(RUN[: RUN.index(line) + 1], id="view-served", marks=pytest.mark.server)
        for line in serves
    ]


@pytest.mark.parametrize("lines", _params())
def test_readme_shell_commands_run(lines, tmp_path):
    (tmp_path / "robots").symlink_to(ROOT / "robots")
    for line in lines:
        if " view " in line and "--html" not in line and lines is RUN:
            continue  # the served view is the server tier's
        done = _run(line, tmp_path)
        assert done.returncode == 0, f"{line}\n{done.stdout[-2000:]}\n{done.stderr[-2000:]}"
    if lines is RUN:
        assert (tmp_path / "gait.json").stat().st_size > 0
        assert "<html" in (tmp_path / "my_hopper.html").read_text()[:5000].lower()
        assert '<mass value="13.0"' in (tmp_path / "my_hopper.urdf").read_text()
    else:
        assert "http://127.0.0.1" in done.stdout  # the URL to open


def test_the_layout_in_readme_is_the_layers_contract():
    """README's text picture lists the layers of pyproject.toml's import-linter contract, in order."""
    import tomllib

    contract = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["importlinter"]["contracts"]
    layers = next(c for c in contract if c["id"] == "layers")["layers"]
    block = README[README.index("## Layout") :].split("```")[1].strip().splitlines()
    pictured = [line.split("  ")[0].strip() for line in block]
    assert pictured == [layer.strip() for layer in layers]
