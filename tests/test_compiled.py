"""The compiled core's own machinery: which backend a name selects, the C++ integrator's tables,
``hopper --version``, and the refusal of a core built from other sources. Its results against
the Python path are the engine contract's (``test_engines*.py``).

CI builds the core and sets HOPPER_REQUIRE_COMPILED=1, so that these tests cannot skip there.
"""

import os
from pathlib import Path

import pytest
from engine_cases import paper

import hopper_pin as hp
from hopper_pin.dynamics import PinocchioDynamics
from hopper_pin.engine import compiled
from hopper_pin.engine.compiled import CompiledDynamics

ROOT = Path(__file__).resolve().parent.parent

if compiled.unavailable() is not None:
    if os.environ.get("HOPPER_REQUIRE_COMPILED"):
        raise RuntimeError(f"HOPPER_REQUIRE_COMPILED is set but {compiled.unavailable()}")
    pytest.skip(compiled.unavailable(), allow_module_level=True)


def test_backend_names(monkeypatch):
    assert compiled.backend("python") is PinocchioDynamics
    assert compiled.backend("compiled") is CompiledDynamics
    monkeypatch.setenv("HOPPER_PIN_BACKEND", "python")  # read by nothing: the default is auto
    assert compiled.backend() is CompiledDynamics
    assert compiled.backend("auto") is CompiledDynamics
    assert hp.ApexMap(paper("chls_r0")).backend is CompiledDynamics
    with pytest.raises(hp.InputError, match="backend: expected one of auto, python, compiled"):
        compiled.backend("fast")


def test_dop853_tables_are_scipys():
    """The C++ tables are the generator's output from the installed scipy, bit for bit."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("gen", ROOT / "scripts" / "gen_dop853.py")
    gen = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(gen)
    assert (ROOT / "hopper_pin" / "engine" / "_core" / "dop853_tables.hpp").read_text() == gen.header()


def test_version_says_whether_the_core_is_there():
    import subprocess
    import sys

    out = subprocess.run(
        [sys.executable, "-m", "hopper_pin.cli", "--version"], capture_output=True, text=True
    )
    assert out.returncode == 0 and "compiled core on Pinocchio" in out.stdout


def test_a_core_built_from_other_sources_is_refused(tmp_path, monkeypatch):
    """An editable install whose C++ changed since it was built: the fingerprint of the sources
    beside the module no longer matches the one compiled in, and the core is not used."""
    core = compiled._import_core()
    assert core.SOURCE_SHA256 == compiled._source_sha256()
    folder = tmp_path / "_core"
    folder.mkdir()
    for name in compiled.SOURCES:
        text = (ROOT / "hopper_pin" / "engine" / "_core" / name).read_text()
        (folder / name).write_text(text + ("\n// changed\n" if name == "core.cpp" else ""))
    monkeypatch.setattr(compiled, "__file__", str(tmp_path / "compiled.py"))
    assert compiled._source_sha256() != core.SOURCE_SHA256
    assert "built from other sources" in compiled.unavailable()
    with pytest.raises(
        hp.InputError, match="backend compiled: the compiled core was built from other sources"
    ):
        compiled.backend("compiled")
    assert compiled.backend() is PinocchioDynamics
