"""The compiled core against the Python reference path: terms, steps, falls, fixed points and
multipliers on the paper's five models (both feet) and the example robots.

The core's integrator follows scipy's DOP853 step for step, so the two paths take the same steps
(equal evaluation counts) and differ only by round-off in the arithmetic's order. CI builds the
core and sets HOPPER_REQUIRE_COMPILED=1, so that these tests cannot skip there.
"""

import json
import os
from pathlib import Path

import numpy as np
import pytest

import hopper_pin as hp
from hopper_pin.dynamics.derivatives import Derivatives
from hopper_pin.dynamics.terms import PinocchioDynamics, energy, impact, stance_solution
from hopper_pin.engine import compiled
from hopper_pin.engine.compiled import CompiledDynamics
from hopper_pin.hybrid.phases import PhaseDynamics
from hopper_pin.hybrid.simulation import simulate

ROOT = Path(__file__).resolve().parent.parent
REGRESSION = json.loads((Path(__file__).parent / "data" / "regression_paper.json").read_text())["cases"]
CASES = [k for k, v in REGRESSION.items() if v is not None]
EXAMPLES = sorted((ROOT / "robots" / "examples").glob("*.urdf"))

if compiled.unavailable() is not None:
    if os.environ.get("HOPPER_REQUIRE_COMPILED"):
        raise RuntimeError(f"HOPPER_REQUIRE_COMPILED is set but {compiled.unavailable()}")
    pytest.skip(compiled.unavailable(), allow_module_level=True)


def paper(case: str) -> hp.Hopper:
    name, radius = case.split("_r")
    return hp.load(name, overrides={"foot.radius": float(radius)})


def start_of(hopper: hp.Hopper) -> np.ndarray:
    """The stored guess, or a plain hop (z 1 m, 3 m/s) for a robot that stores none."""
    if hopper.guess is not None:
        return hopper.guess
    x = np.zeros(hopper.layout.section_size)
    x[hopper.layout.index("z")] = 1.0
    x[hopper.layout.index("xdot")] = 3.0
    return x


def robots():
    yield from ((case, paper(case)) for case in CASES)
    yield from ((path.stem, hp.load(path)) for path in EXAMPLES)


ROBOTS = list(robots())


def random_states(hopper: hp.Hopper, rng: np.random.Generator, count: int):
    layout = hopper.layout
    for _ in range(count):
        q = rng.uniform(-0.6, 0.6, layout.nq)
        q[1] = rng.uniform(0.8, 1.2)
        for i, r in zip(layout.held, layout.rest):
            q[i] = r * rng.uniform(0.6, 1.0)
        yield np.concatenate((q, rng.normal(scale=2.0, size=layout.nq)))


@pytest.mark.parametrize("name,hopper", ROBOTS, ids=[n for n, _ in ROBOTS])
def test_terms_agree_with_pinocchio_from_python(name, hopper, rng):
    """Flight and stance flows, ground force, impact and energy at random states: the same
    Pinocchio model on both sides (it crossed as its own serialization), so to round-off."""
    dyn, core = PinocchioDynamics(hopper), CompiledDynamics(hopper).core
    flows, n = PhaseDynamics(dyn), hopper.layout.nq
    for y in random_states(hopper, rng, 10):
        scale = 1.0 + np.abs(flows.flight_flow(0.0, y)).max()
        np.testing.assert_allclose(core.flight_flow(y), flows.flight_flow(0.0, y), rtol=0, atol=1e-12 * scale)
        qdd, lam = stance_solution(dyn, y[:n], y[n:])
        qdd_c, lam_c = core.stance(y)
        np.testing.assert_allclose(qdd_c, qdd, rtol=0, atol=1e-11 * (1 + np.abs(qdd).max()))
        np.testing.assert_allclose(lam_c, lam, rtol=0, atol=1e-11 * (1 + np.abs(lam).max()))
        M, _, J, _ = dyn.stance_terms(y[:n], y[n:])
        v_plus, impulse = impact(M, J, y[n:])
        y_plus, impulse_c = core.impact(y)
        np.testing.assert_allclose(y_plus, np.concatenate((y[:n], v_plus)), rtol=0, atol=1e-12)
        np.testing.assert_allclose(impulse_c, impulse, rtol=0, atol=1e-12)
        e = energy(dyn, y[:n], y[n:]).total
        assert core.energy(y) == pytest.approx(e, rel=1e-13, abs=1e-12)


def assert_same_simulation(a, b, atol: float) -> None:
    """Two simulations with the same events, steps and fall (``atol`` on states and times)."""
    assert a.nfev == b.nfev
    assert len(a.steps) == len(b.steps) and len(a.events) == len(b.events)
    for p, q in zip(a.apexes, b.apexes):
        np.testing.assert_allclose(q, p, rtol=0, atol=atol)
    for p, q in zip(a.events, b.events):
        assert p.kind == q.kind
        assert q.t == pytest.approx(p.t, abs=atol)
        np.testing.assert_allclose(q.before, p.before, rtol=0, atol=atol * (1 + np.abs(p.before).max()))
        np.testing.assert_allclose(q.after, p.after, rtol=0, atol=atol * (1 + np.abs(p.after).max()))
        assert q.energy_before == pytest.approx(p.energy_before, abs=atol * (1 + abs(p.energy_before)))
        assert q.energy_after == pytest.approx(p.energy_after, abs=atol * (1 + abs(p.energy_after)))
        if p.impulse is not None:
            np.testing.assert_allclose(
                q.impulse, p.impulse, rtol=0, atol=atol * (1 + np.abs(p.impulse).max())
            )
    for p, q in zip(a.steps, b.steps):
        for key in ("flight_time", "stance_time", "min_leg_length"):
            assert getattr(q, key) == pytest.approx(getattr(p, key), abs=atol), key
    assert (a.fall is None) == (b.fall is None)
    if a.fall is not None:
        assert (a.fall.reason, a.fall.phase, a.fall.message) == (b.fall.reason, b.fall.phase, b.fall.message)
        assert b.fall.t == pytest.approx(a.fall.t, abs=atol)
        scale = 1 + np.abs(np.nan_to_num(a.fall.state)).max()
        np.testing.assert_allclose(b.fall.state, a.fall.state, rtol=0, atol=atol * scale, equal_nan=True)


@pytest.mark.parametrize("name,hopper", ROBOTS, ids=[n for n, _ in ROBOTS])
def test_one_step_takes_the_same_steps(name, hopper):
    """Same number of right-hand side evaluations (the same DOP853 steps), events to 1e-10 (the
    core's agreement target; at most 3.5e-13 measured after the hot loop's rewrite, 1e-11 to
    4e-11 before it, with the Python path's BLAS kernels changing its round-off from one CPU to
    another)."""
    x = np.array(REGRESSION[name]["apex"]) if name in REGRESSION else start_of(hopper)
    a = simulate(PinocchioDynamics(hopper), x, 1)
    b = simulate(CompiledDynamics(hopper), x, 1)
    assert b.trajectory is None
    assert_same_simulation(a, b, 1e-10)


def gaits_agree(case: str, reference: str, backend: str) -> None:
    """find_gait on two backends: the fixed point, every multiplier (exact DP), losses, period
    and the open-loop fall agree to 1e-10."""
    hopper, start = paper(case), np.array(REGRESSION[case]["start"])
    a = hp.find_gait(hopper, 5.0, guess=start, backend=reference).best
    b = hp.find_gait(hopper, 5.0, guess=start, backend=backend).best
    np.testing.assert_allclose(b.apex, a.apex, rtol=0, atol=1e-10)
    scale = np.abs(a.eigen.values).max()
    np.testing.assert_allclose(b.eigen.values, a.eigen.values, rtol=0, atol=1e-10 * scale)
    for key in ("impact_loss", "liftoff_loss", "energy_change", "period", "stance_time", "min_grf_z"):
        assert getattr(b.measures, key) == pytest.approx(getattr(a.measures, key), abs=1e-10), key
    assert (b.steps_survived, b.fall_reason) == (a.steps_survived, a.fall_reason)


@pytest.mark.parametrize("case", CASES)
def test_fixed_points_and_multipliers_agree(case):
    """find_gait on the Python path and on the compiled core."""
    gaits_agree(case, "python", "compiled")


def test_falls_are_the_same(rng):
    """Each way a simulation ends early, worded as the Python path words it."""
    hopper = paper("utcs_r0.05")
    x = np.array(REGRESSION["utcs_r0.05"]["apex"])
    py, cc = PinocchioDynamics(hopper), CompiledDynamics(hopper)
    low = x.copy()
    low[0] = 0.3  # the foot below the ground at apex
    cases = [
        (x, {"steps": 40}),  # the open-loop fall of an unstable cycle
        (x, {"steps": 1, "max_phase_time": 0.05}),  # no touchdown in time
        (x, {"steps": 1, "max_phase_evaluations": 50}),  # work limit
        (np.full_like(x, np.nan), {"steps": 1}),  # not finite
        (low, {"steps": 1}),
    ]
    reasons = []
    for apex, options in cases:
        steps = options.pop("steps")
        a, b = simulate(py, apex, steps, **options), simulate(cc, apex, steps, **options)
        assert a.fall is not None
        assert_same_simulation(a, b, 1e-7 if steps > 1 else 1e-11)
        reasons.append(str(a.fall.reason))
    assert reasons[1:] == ["no_touchdown", "work_limit", "not_finite", "no_touchdown"]


def test_batch_on_threads_equals_one_by_one(rng):
    """apex_batch on two threads (without the GIL) gives each row's map, NaN where it falls."""
    hopper = paper("chls_r0")
    core = CompiledDynamics(hopper).core
    x = np.array(REGRESSION["chls_r0"]["apex"])
    X = x + rng.normal(scale=1e-3, size=(7, len(x)))
    X[3, 0] = 0.2  # falls: the foot below the ground
    leg = 0.2 * hopper.rest_leg_length
    out, nfev = core.apex_batch(X, 1, 1e-8, 1e-10, 5.0, 100_000, leg, threads=2)
    for i, row in enumerate(X):
        one = simulate(CompiledDynamics(hopper), row, 1)
        if one.success:
            np.testing.assert_array_equal(out[i], one.apexes[-1])
            assert nfev[i] == one.nfev
        else:
            assert np.isnan(out[i]).all()
    assert np.isnan(out[3]).all()


@pytest.mark.parametrize("case", ["chls_r0", "utcs_r0.05"])
def test_recorded_runs_agree(case):
    """A recorded run (views, figures, ground-force statistics): the same samples, phases and
    events, the dense trajectory equal at any time, the same ground-force minimum."""
    hopper = paper(case)
    x = np.array(REGRESSION[case]["apex"])
    a = simulate(PinocchioDynamics(hopper), x, 2, record=True)
    b = simulate(CompiledDynamics(hopper), x, 2, record=True)
    assert_same_simulation(a, b, 1e-10)  # as one step (above)
    ta, tb = a.trajectory, b.trajectory
    assert ta.t.shape == tb.t.shape and (ta.phase == tb.phase).all()
    times = np.linspace(0.0, a.events[-1].t, 200)
    np.testing.assert_allclose(tb.sample(times)[0], ta.sample(times)[0], rtol=0, atol=1e-10)
    # sample times follow the solver's points, whose step sizes agree to about 1e-8 relative
    np.testing.assert_allclose(tb.t, ta.t, rtol=0, atol=1e-7)
    np.testing.assert_allclose(tb.energy, ta.energy, rtol=1e-9)
    for p, q in zip(a.steps, b.steps):
        assert q.min_grf_z == pytest.approx(p.min_grf_z, abs=1e-9)
        assert q.negative_grf_time == pytest.approx(p.negative_grf_time, abs=1e-9)


class _Inputs:
    """A controller: ``apex(k)`` at each apex, ``touchdown(k)`` right after each impact and
    ``bottom(k)`` at the bottom of each stance (if given)."""

    def __init__(self, apex, touchdown=None, bottom=None) -> None:
        self.apex, self.touchdown = apex, touchdown
        self.at_bottom = None if bottom is None else (lambda k, y: bottom(k))

    def __call__(self, k, apex):
        return self.apex(k)

    def at_touchdown(self, k, y):
        return self.touchdown(k) if self.touchdown else {}


CONTROLLED = {
    "a spring's rest at apex": lambda h: _Inputs(lambda k: {"hip.rest": 0.002 * k}),
    "a held joint's rest (the flight model locked again)": lambda h: _Inputs(
        lambda k: {"leg.rest": 0.5 + 1e-3 * k}
    ),
    "rests at apex and at touchdown": lambda h: _Inputs(
        lambda k: {"hip.rest": 1e-3 * k, "leg.rest": 0.5 - 5e-4 * k}, lambda k: {"hip.rest": 3e-3}
    ),
    "rests at apex, at touchdown and at the bottom": lambda h: _Inputs(
        lambda k: {"hip.rest": 1e-3 * k, "leg.rest": 0.5},
        lambda k: {"hip.rest": 3e-3},
        lambda k: {"leg.rest": 0.5 + 2e-3 * (k + 1)},
    ),
    "another parameter (a model of its own)": lambda h: _Inputs(
        lambda k: {"hip.stiffness": h.value("hip.stiffness") * (1 + 0.01 * k)}
    ),
}


@pytest.mark.parametrize("what", CONTROLLED)
@pytest.mark.parametrize("case,steps,atol", [("chls_r0", 3, 1e-10), ("utcs_r0.05", 1, 1e-11)])
def test_controlled_runs_agree(what, case, steps, atol):
    """A controller changes the model at apexes, at touchdown and at the bottom of the stance: the
    core runs each step on the core of the values in force and gives the Python path's events,
    steps, inputs and injected energy (UTCS's multipliers of about 30 amplify round-off, so one
    step there)."""
    hopper = paper(case)
    x = np.array(REGRESSION[case]["apex"])
    a = simulate(PinocchioDynamics(hopper), x, steps, controller=CONTROLLED[what](hopper))
    b = simulate(CompiledDynamics(hopper), x, steps, controller=CONTROLLED[what](hopper))
    assert a.success and len(a.steps) == steps
    assert_same_simulation(a, b, atol)
    for p, q in zip(a.steps, b.steps):
        assert q.inputs == p.inputs
        # relative: the run at the bottom pumps energy in (about 5 J by the third step), and its
        # injected energy inherits the states' round-off (2e-11 apart there)
        assert q.injected == pytest.approx(p.injected, rel=1e-12, abs=1e-12)
    if "touchdown" in what:
        assert a.steps[-1].injected != 0.0


def test_a_fall_before_the_bottom_is_the_same_fall_on_the_core():
    """Dropped from 3 m higher, CHLS hits the ground with its trunk while still coming down (in the
    compression, before the bottom of the stance): the same fall, time and state on both paths."""
    hopper = paper("chls_r0")
    x = np.array(REGRESSION["chls_r0"]["apex"])
    x[hopper.layout.index("z")] += 3.0
    runs = [
        simulate(dyn, x, 2, controller=_Inputs(lambda k: {}, None, lambda k: {"leg.rest": 0.51}))
        for dyn in (PinocchioDynamics(hopper), CompiledDynamics(hopper))
    ]
    assert runs[0].fall.reason is hp.FallReason.TRUNK_ON_GROUND and runs[0].fall.phase == "stance"
    assert runs[0].fall.state[hopper.layout.nq + 1] < 0  # still coming down: before the bottom
    assert_same_simulation(*runs, 1e-10)


def test_a_refused_input_is_refused_on_the_core_too():
    """A rest the model refuses (the foot above the hip) raises the loader's error on both paths."""
    hopper = paper("chls_r0")
    x = np.array(REGRESSION["chls_r0"]["apex"])
    messages = []
    for dyn in (PinocchioDynamics(hopper), CompiledDynamics(hopper)):
        with pytest.raises(hp.HopperModelError) as err:
            simulate(dyn, x, 2, controller=_Inputs(lambda k: {"leg.rest": -3.0 if k else 0.5}))
        messages.append(str(err.value))
    assert messages[0] == messages[1] and "not below the hip" in messages[0]


def test_a_recorded_controlled_run_stays_on_python():
    """The recorder samples each step's own model on the Python path: such runs stay there."""
    hopper = paper("chls_r0")
    x = np.array(REGRESSION["chls_r0"]["apex"])
    controller = _Inputs(lambda k: {"hip.rest": 0.002 * k})
    a = simulate(PinocchioDynamics(hopper), x, 2, controller=controller, record=True)
    b = simulate(CompiledDynamics(hopper), x, 2, controller=controller, record=True)
    np.testing.assert_array_equal(b.apexes[-1], a.apexes[-1])
    np.testing.assert_array_equal(b.trajectory.y, a.trajectory.y)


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


@pytest.mark.parametrize("name,hopper", ROBOTS, ids=[n for n, _ in ROBOTS])
def test_derivatives_agree_with_the_python_ones(name, hopper, rng):
    """Flow Jacobians, the impact's Jacobian and the guard gradients against derivatives.py (the
    same formulas; derivatives.py is itself checked against central differences)."""
    der, core = Derivatives(PinocchioDynamics(hopper)), CompiledDynamics(hopper).core
    for y in random_states(hopper, rng, 5):
        for got, want in [
            (core.flow_jacobian(0, y), der.flight_jacobian(y)),
            (core.flow_jacobian(1, y), der.stance_jacobian(y)),
            (core.impact_jacobian(y), der.impact_jacobian(y)),
            (core.guard_gradient(0, y), der.touchdown_gradient(y)),
            (core.guard_gradient(1, y), der.liftoff_gradient(y)),
        ]:
            np.testing.assert_allclose(got, want, rtol=0, atol=1e-11 * (1 + np.abs(want).max()))


def sensitivities_agree(reference, backend):
    """DP (to 1e-10) and dP/dp in the hip stiffness, foot radius (at its bound 0) and speed (to
    1e-8 per column) of UTCS's point-foot cycle, from the variational equations on two backends;
    the second's Monodromy."""
    hopper = paper("utcs_r0")
    x = np.array(REGRESSION["utcs_r0"]["apex"])
    wrt = ("hip.stiffness", "foot.radius", "speed")
    a = hp.ApexMap(hopper, backend=reference, method="variational").jacobian(x, wrt=wrt)
    b = hp.ApexMap(hopper, backend=backend, method="variational").jacobian(x, wrt=wrt)
    np.testing.assert_allclose(b.matrix, a.matrix, rtol=0, atol=1e-10 * np.abs(a.matrix).max())
    for k in range(len(wrt)):
        col = a.parameter_jacobian[:, k]
        np.testing.assert_allclose(b.parameter_jacobian[:, k], col, rtol=0, atol=1e-8 * np.abs(col).max())
    return b


def test_parameter_sensitivities_agree():
    """dP/dp from the compiled variational equations against the Python ones (same difference
    formulas for the explicit partials, one-sided at the radius's bound 0)."""
    assert sensitivities_agree(PinocchioDynamics, CompiledDynamics).evaluations == 1


def test_batched_finite_differences_equal_the_column_by_column_ones():
    """The compiled FD monodromy (one batch of 12 maps, or 24 with the check) is the same
    matrix as map by map, and the Python path's batch is a loop of maps."""
    hopper = paper("utcs_r0.05")
    x = np.array(REGRESSION["utcs_r0.05"]["apex"])
    fast = hp.ApexMap(hopper, backend=CompiledDynamics, threads=2, method="fd").jacobian(x, check=True)
    assert fast.evaluations == 24
    one = hp.ApexMap(hopper, backend=CompiledDynamics, method="fd")
    eps = one.eps
    cols = []
    for j in range(len(x)):
        e = np.zeros(len(x))
        e[j] = eps
        plus = one(x + e, rtol=one.fd_rtol, atol=one.fd_atol).apex
        minus = one(x - e, rtol=one.fd_rtol, atol=one.fd_atol).apex
        cols.append((plus - minus) / (2 * eps))
    np.testing.assert_array_equal(fast.matrix, np.column_stack(cols))
    X = x + np.outer([0.0, 1e-3, -1e-3], np.ones(len(x)))
    py = hp.ApexMap(hopper, backend=PinocchioDynamics).batch(X)
    np.testing.assert_allclose(hp.ApexMap(hopper, backend=CompiledDynamics).batch(X), py, rtol=0, atol=1e-10)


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
