"""The compiled core's own machinery: which backend a name selects, the C++ integrator's tables,
``hopper --version``, and the refusal of a core built from other sources. Its results against
the Python path are the engine contract's (``test_engines*.py``).

CI builds the core and sets HOPPER_REQUIRE_COMPILED=1, so that these tests cannot skip there.
"""

import importlib
import os
from pathlib import Path

import numpy as np
import pytest
from engine_cases import REGRESSION, paper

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


def _bare_core(hopper: hp.Hopper):
    """A core of ``hopper`` as ``compiled._build`` makes it, before its phase table is set."""
    dyn = CompiledDynamics(hopper)
    codes, layout = dyn.codes, hopper.layout
    module = importlib.import_module("hopper_pin.engine._core")
    return dyn, module.Core(
        *dyn.serialized, hopper.foot.contact_frame, hopper.foot.centre_frame, hopper.hip_joint,
        float(hopper.foot.radius), [s.index for s in hopper.springs], [codes.laws[s.law.name] for s in hopper.springs],
        [float(s.stiffness) for s in hopper.springs], [float(s.rest) for s in hopper.springs], list(layout.held),
        [float(r) for r in layout.rest], list(layout.section_index),
    )  # fmt: skip


def test_the_core_takes_only_a_phase_table_that_ends_each_step():
    """The table crosses as codes once; a table with a loop of phases that never reaches the
    section (a run would never end, with the GIL released), a transition at a guard without a
    gradient, or a second table is refused, and a core without one runs nothing."""
    hopper = paper("chls_r0")
    dyn, core = _bare_core(hopper)
    codes, x = dyn.codes, np.array(REGRESSION["chls_r0"]["apex"])
    with pytest.raises(ValueError, match="no phase table"):
        core.simulate(x, 1, 1e-8, 1e-10, 5.0, 1000, 0.1, 0.0)
    flight, trunk, touchdown = (
        codes.modes["flight"],
        codes.guards["trunk_on_ground"],
        codes.guards["touchdown"],
    )
    td, none = codes.event(hp.EventKind.TOUCHDOWN), codes.resets["none"]
    with pytest.raises(ValueError, match="loop of phases"):
        core.set_phases(
            [flight, flight], [[touchdown], [touchdown]], [[td], [td]], [[none], [none]], [[1], [0]]
        )
    with pytest.raises(ValueError, match="without a gradient"):
        core.set_phases([flight], [[trunk]], [[td]], [[none]], [[codes.next["section"]]])
    with pytest.raises(ValueError, match="sizes"):
        core.set_phases([flight], [], [], [], [])
    core.set_phases(*codes.table(hp.hybrid.hopper_system(dyn, 0.0)))
    with pytest.raises(ValueError, match="set twice"):
        core.set_phases(*codes.table(hp.hybrid.hopper_system(dyn, 0.0)))
    with pytest.raises(ValueError, match="bad start phase"):
        core.simulate(x, 1, 1e-8, 1e-10, 5.0, 1000, 0.1, 0.0, False, 4)
    with pytest.raises(ValueError, match="bad start phase"):
        core.simulate(x, 1, 1e-8, 1e-10, 5.0, 1000, 0.1, 0.0, False, 1)  # no start state
    r = core.simulate(x, 1, 1e-8, 1e-10, 5.0, 100_000, 0.1, 0.0)
    assert r.fall_kind < 0 and len(r.apexes) == 2
