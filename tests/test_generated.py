"""The generated tier's own machinery (codegen.py): its code against the direct Pinocchio calls
of the same core, refusal of code that does not fit the model, the cache, the compilation of
the generator's parts, the fallback to direct calls where code cannot be built, and the CLI's
``--backend generated``. Its results against the Python path are the engine contract's
(``test_engines*.py``).

The generator is compiled once per machine (about 2 minutes on 2 cores) into the user's cache
(``codegen.cache_dir``); CI installs CasADi with the test extra and sets
HOPPER_REQUIRE_COMPILED=1, so that these tests cannot skip there.
"""

import json
import os
from pathlib import Path

import numpy as np
import pytest
from engine_cases import ROBOTS

import hopper_pin as hp
from hopper_pin.engine import codegen, compiled
from hopper_pin.engine.compiled import CompiledDynamics, GeneratedDynamics

WHY = compiled.unavailable() or codegen.unavailable()
if WHY is not None:
    if os.environ.get("HOPPER_REQUIRE_COMPILED"):
        raise RuntimeError(f"HOPPER_REQUIRE_COMPILED is set but {WHY}")
    pytest.skip(WHY, allow_module_level=True)


def texts(hopper: hp.Hopper) -> tuple[str, str, int]:
    return *CompiledDynamics(hopper).serialized, hopper.foot.contact_frame


@pytest.mark.parametrize("name,hopper", ROBOTS, ids=[n for n, _ in ROBOTS])
def test_generated_terms_and_jacobians_agree_with_the_direct_calls(name, hopper):
    """At 32 random states: stance accelerations and ground forces and flight accelerations to
    1e-12, both phases' flow Jacobians (from the generated tensors, against Pinocchio's analytical
    derivatives) to 1e-11 relative (as the core's against derivatives.py's)."""
    gen, direct = GeneratedDynamics(hopper).core, CompiledDynamics(hopper).core
    assert gen.has_generated and not direct.has_generated, name

    def close(a, b, tol):
        a, b = np.asarray(a), np.asarray(b)
        return np.max(np.abs(a - b) / np.maximum(1.0, np.maximum(np.abs(a), np.abs(b)))) < tol

    for y in codegen.sample_states(gen.n, 32, seed=1):
        (qa, la), (qb, lb) = gen.stance(y), direct.stance(y)
        assert close(qa, qb, 1e-12) and close(la, lb, 1e-12), name
        assert close(gen.flight_flow(y), direct.flight_flow(y), 1e-12), name
        for mode in (0, 1):
            assert close(gen.flow_jacobian(mode, y, generated=True), gen.flow_jacobian(mode, y), 1e-11), name


def test_code_generated_for_another_model_is_refused():
    """The check at load: CHLS's code in UTCS's core differs, is refused, and the core keeps its
    direct calls."""
    utcs = CompiledDynamics(hp.load("utcs"))
    before = utcs.core.stance(np.r_[0.0, 1.0, 0.1, -0.1, 1.0, np.zeros(5)])
    with pytest.raises(codegen.GenerationError, match="differs from the direct Pinocchio calls"):
        codegen.attach(utcs.core, *texts(hp.load("chls")), quiet=True)
    assert not utcs.core.has_generated
    after = utcs.core.stance(np.r_[0.0, 1.0, 0.1, -0.1, 1.0, np.zeros(5)])
    np.testing.assert_array_equal(after[0], before[0])


def test_each_model_and_parameter_set_is_generated_once_and_cached():
    chls = hp.load("chls")
    first = codegen.library(*texts(chls), quiet=True)
    stamp = first.stat().st_mtime_ns
    assert codegen.library(*texts(chls), quiet=True) == first and first.stat().st_mtime_ns == stamp
    other = codegen.library(*texts(chls.with_parameters({"trunk.mass": 21.0})), quiet=True)
    assert other != first and other.parent == first.parent
    assert oct(first.parent.stat().st_mode & 0o777) == "0o700"


def test_find_gait_runs_on_generated_code_from_the_cli(tmp_path):
    import subprocess
    import sys

    from conftest import run_cli

    out = tmp_path / "gait.json"
    r = run_cli("find-gait", "--model", "chls", "--backend", "generated", "--json", str(out))
    assert r.returncode == 0, r.stderr
    assert json.loads(out.read_text())["settings"]["backend"] == "generated"
    version = subprocess.run(
        [sys.executable, "-m", "hopper_pin.cli", "--version"], capture_output=True, text=True
    )
    assert version.returncode == 0 and "generated code available" in version.stdout


@pytest.mark.compiler
def test_a_part_that_fails_to_compile_ends_the_others_and_says_why(tmp_path):
    """The generator's parts compile at once (``codegen._run_all``): the first failure is the
    error, with its compiler line, and the parts still compiling end at once with the programs
    they started (here a shell's ``sleep``, as a compiler driver's ``cc1plus``)."""
    sleeper = f"sleep 30 & echo $! > {tmp_path}/pid; wait; touch {tmp_path}/finished"
    failing = f"while [ ! -s {tmp_path}/pid ]; do sleep 0.01; done; echo 'part.cpp:9: error: expected ;' >&2; exit 1"
    with pytest.raises(
        codegen.GenerationError, match=r"^compiling failed \(part.cpp:9: error: expected ;\)$"
    ):
        codegen._run_all([["sh", "-c", sleeper], ["sh", "-c", failing]], "compiling", 60)
    stat = Path(f"/proc/{int((tmp_path / 'pid').read_text())}/stat")
    ended = not stat.exists() or stat.read_text().split(") ")[-1][0] in "ZX"  # gone, or dead and unreaped
    assert ended and not (tmp_path / "finished").exists()


@pytest.mark.compiler
def test_parts_beyond_the_memory_for_them_wait_for_a_free_slot(tmp_path):
    """``jobs=1`` (too little memory for two compilers) runs the parts one after another."""
    log = tmp_path / "log"
    part = "echo start {k} >> {log}; sleep 0.1; echo end {k} >> {log}"
    codegen._run_all([["sh", "-c", part.format(k=k, log=log)] for k in range(3)], "compiling", 60, jobs=1)
    assert log.read_text().split("\n")[:-1] == [f"{w} {k}" for k in range(3) for w in ("start", "end")]
    assert codegen._compile_jobs() >= 1


def test_where_the_code_cannot_be_built_the_core_runs_on_direct_calls(tmp_path, monkeypatch):
    blocker = tmp_path / "not-a-folder"
    blocker.write_text("")
    monkeypatch.setenv(codegen.CACHE_ENVIRONMENT, str(blocker / "cache"))
    dyn = GeneratedDynamics(hp.load("chls"))
    with pytest.warns(UserWarning, match="cannot make the cache folder .*runs on direct Pinocchio calls"):
        assert not dyn.generated
    assert dyn.core is not None and not dyn.core.has_generated


@pytest.mark.compiler
def test_processes_that_start_together_build_a_model_once(tmp_path, monkeypatch):
    """Two processes ask for the same model's code in an empty cache at the same time: both get
    the one complete library (a lock and an atomic rename), and no temporary file is left."""
    import shutil
    import subprocess
    import sys

    program = codegen.generator(quiet=True)
    cache = tmp_path / "cache"
    (cache / program.parent.name).mkdir(parents=True)
    shutil.copy2(program, cache / program.parent.name / program.name)
    script = (
        "import hopper_pin as hp; from hopper_pin.engine import codegen; from hopper_pin.engine.compiled import CompiledDynamics; "
        "h = hp.load('utes'); print(codegen.library(*CompiledDynamics(h).serialized, h.foot.contact_frame))"
    )
    env = {**os.environ, codegen.CACHE_ENVIRONMENT: str(cache)}
    runs = [
        subprocess.Popen([sys.executable, "-c", script], env=env, stdout=subprocess.PIPE, text=True)
        for _ in range(2)
    ]
    paths = {run.communicate(timeout=300)[0].strip() for run in runs}
    assert all(run.returncode == 0 for run in runs) and len(paths) == 1
    assert sorted(p.name for p in (cache / "models").iterdir()) == [".lock", os.path.basename(paths.pop())]
