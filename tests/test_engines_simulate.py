"""The engine contract (``engine_cases.py``) on runs: each engine's simulations, falls and
controlled runs, and those of the engines on the compiled core against the Python path's.

The core's integrator follows scipy's DOP853 step for step, so the engines take the same steps
(equal evaluation counts) and differ only by round-off in the arithmetic's order.
"""

from __future__ import annotations

from functools import cache

import numpy as np
import pytest
from engine_cases import (
    CONTROLLED,
    CORES,
    ENGINES,
    REFERENCE,
    REGRESSION,
    ROBOTS,
    Inputs,
    apex_of,
    assert_same_simulation,
    dynamics,
    paper,
    start_of,
)

import hopper_pin as hp
from hopper_pin.hybrid import simulate

HOPPERS = dict(ROBOTS)


@cache
def one_step(engine: str, name: str) -> hp.Simulation:
    hopper = HOPPERS[name]
    x = apex_of(name) if name in REGRESSION else start_of(hopper)
    return simulate(dynamics(engine, hopper), x, 1)


@pytest.mark.parametrize("name", list(HOPPERS))
@pytest.mark.parametrize("engine", CORES)
def test_one_step_takes_the_same_steps(engine, name):
    """Same number of right-hand side evaluations (the same DOP853 steps), events to 1e-10 (the
    core's agreement target; at most 3.5e-13 measured after the hot loop's rewrite, 1e-11 to
    4e-11 before it, with the Python path's BLAS kernels changing its round-off from one CPU to
    another)."""
    b = one_step(engine, name)
    assert b.trajectory is None
    assert_same_simulation(one_step(REFERENCE, name), b, 1e-10)


FALLS = [
    ("the open-loop fall of an unstable cycle", None, 40, {}),
    ("no touchdown in time", None, 1, {"max_phase_time": 0.05}),
    ("work limit", None, 1, {"max_phase_evaluations": 50}),
    ("not finite", np.nan, 1, {}),
    ("the foot below the ground at apex", 0.3, 1, {}),
]
"""How a run ends early: (what, the apex's first entry, or NaN for the whole apex, or None for the
stored apex; steps; simulate's options)."""


@cache
def falls(engine: str) -> list[hp.Simulation]:
    hopper = paper("utcs_r0.05")
    dyn, x = dynamics(engine, hopper), apex_of("utcs_r0.05")
    runs = []
    for _, first, steps, options in FALLS:
        apex = x.copy()
        if first is not None:
            apex[0 if np.isfinite(first) else slice(None)] = first
        runs.append(simulate(dyn, apex, steps, **options))
    return runs


@pytest.mark.parametrize("engine", ENGINES)
def test_each_way_a_run_ends_early(engine):
    """Each way a simulation ends early, on every engine, worded as the Python path words it."""
    runs = falls(engine)
    assert all(run.fall is not None for run in runs)
    reasons = [str(run.fall.reason) for run in runs]
    assert reasons[1:] == ["no_touchdown", "work_limit", "not_finite", "no_touchdown"]
    if engine != REFERENCE:
        for (_, _, steps, _), a, b in zip(FALLS, falls(REFERENCE), runs):
            assert_same_simulation(a, b, 1e-7 if steps > 1 else 1e-11)


@pytest.mark.parametrize("engine", CORES)
def test_batch_on_threads_equals_one_by_one(engine, rng):
    """The core's apex_batch on two threads (without the GIL) gives each row's map as a run on
    the same engine does, NaN where it falls."""
    hopper = paper("chls_r0")
    core = dynamics(engine, hopper).core
    x = apex_of("chls_r0")
    X = x + rng.normal(scale=1e-3, size=(7, len(x)))
    X[3, 0] = 0.2  # falls: the foot below the ground
    leg = 0.2 * hopper.rest_leg_length
    out, nfev = core.apex_batch(X, 1, 1e-8, 1e-10, 5.0, 100_000, leg, threads=2)
    for i, row in enumerate(X):
        one = simulate(dynamics(engine, hopper), row, 1)
        if one.success:
            np.testing.assert_array_equal(out[i], one.apexes[-1])
            assert nfev[i] == one.nfev
        else:
            assert np.isnan(out[i]).all()
    assert np.isnan(out[3]).all()


@cache
def recorded(engine: str, case: str) -> hp.Simulation:
    return simulate(dynamics(engine, paper(case)), apex_of(case), 2, record=True)


@pytest.mark.parametrize("case", ["chls_r0", "utcs_r0.05"])
@pytest.mark.parametrize("engine", CORES)
def test_recorded_runs_agree(engine, case):
    """A recorded run (views, figures, ground-force statistics): the same samples, phases and
    events, the dense trajectory equal at any time, the same ground-force minimum."""
    a, b = recorded(REFERENCE, case), recorded(engine, case)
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


@cache
def controlled(engine: str, what: str, case: str, steps: int) -> hp.Simulation:
    hopper = paper(case)
    return simulate(dynamics(engine, hopper), apex_of(case), steps, controller=CONTROLLED[what](hopper))


@pytest.mark.parametrize("what", CONTROLLED)
@pytest.mark.parametrize("case,steps,atol", [("chls_r0", 3, 1e-10), ("utcs_r0.05", 1, 1e-11)])
@pytest.mark.parametrize("engine", ENGINES)
def test_controlled_runs_agree(engine, what, case, steps, atol):
    """A controller changes the model at apexes, at touchdown and at the bottom of the stance:
    every engine runs its steps, and the core (on the core of the values in force; a held joint's
    new rest runs the generated engine's flight on direct calls, its code being for the old lock)
    gives the Python path's events, steps, inputs and injected energy (UTCS's multipliers of about
    30 amplify round-off, so one step there)."""
    b = controlled(engine, what, case, steps)
    assert b.success and len(b.steps) == steps
    if "touchdown" in what:
        assert b.steps[-1].injected != 0.0
    if engine != REFERENCE:
        a = controlled(REFERENCE, what, case, steps)
        assert_same_simulation(a, b, atol)
        for p, q in zip(a.steps, b.steps):
            assert q.inputs == p.inputs
            # relative: the run at the bottom pumps energy in (about 5 J by the third step), and its
            # injected energy inherits the states' round-off (2e-11 apart there)
            assert q.injected == pytest.approx(p.injected, rel=1e-12, abs=1e-12)


@cache
def dropped(engine: str) -> hp.Simulation:
    hopper = paper("chls_r0")
    x = apex_of("chls_r0")
    x[hopper.layout.index("z")] += 3.0
    controller = Inputs(lambda k: {}, None, lambda k: {"leg.rest": 0.51})
    return simulate(dynamics(engine, hopper), x, 2, controller=controller)


@pytest.mark.parametrize("engine", ENGINES)
def test_a_fall_before_the_bottom_is_the_same_fall(engine):
    """Dropped from 3 m higher, CHLS hits the ground with its trunk while still coming down (in the
    compression, before the bottom of the stance, whose hook never runs): the same fall, time and
    state on every engine."""
    run = dropped(engine)
    assert run.fall.reason is hp.FallReason.TRUNK_ON_GROUND and run.fall.phase == "stance"
    assert run.fall.message == "trunk on ground in stance" and not run.steps
    assert [e.kind for e in run.events] == [hp.EventKind.TOUCHDOWN]  # no bottom reached
    assert run.fall.state[paper("chls_r0").layout.nq + 1] < 0  # still coming down: before the bottom
    if engine != REFERENCE:
        assert_same_simulation(dropped(REFERENCE), run, 1e-10)


@cache
def refused(engine: str) -> str:
    """The error of a run whose controller sets a rest the model refuses (the foot above the hip)."""
    with pytest.raises(hp.HopperModelError) as err:
        simulate(
            dynamics(engine, paper("chls_r0")),
            apex_of("chls_r0"),
            2,
            controller=Inputs(lambda k: {"leg.rest": -3.0 if k else 0.5}),
        )
    return str(err.value)


@pytest.mark.parametrize("engine", ENGINES)
def test_a_refused_input_is_refused_alike(engine):
    """A rest the model refuses raises the loader's error on every engine, in the same words."""
    assert "not below the hip" in refused(engine)
    assert refused(engine) == refused(REFERENCE)


@pytest.mark.parametrize("engine", CORES)
def test_a_recorded_controlled_run_stays_on_python(engine):
    """The recorder samples each step's own model on the Python path: such runs stay there, and
    equal the Python path's bit for bit."""
    hopper = paper("chls_r0")
    x = apex_of("chls_r0")
    runs = [
        simulate(dyn, x, 2, controller=Inputs(lambda k: {"hip.rest": 0.002 * k}), record=True)
        for dyn in (hp.PinocchioDynamics(hopper), dynamics(engine, hopper))
    ]
    np.testing.assert_array_equal(runs[1].apexes[-1], runs[0].apexes[-1])
    np.testing.assert_array_equal(runs[1].trajectory.y, runs[0].trajectory.y)


@cache
def shortest_leg(engine: str) -> float:
    """CHLS's least leg length (m) over one stance of its cycle, with no collapse in the way."""
    return (
        simulate(dynamics(engine, paper("chls_r0")), apex_of("chls_r0"), 1, min_leg_length=0.01)
        .steps[0]
        .min_leg_length
    )


@pytest.mark.parametrize("engine", ENGINES)
def test_the_leg_collapse_fires_at_its_threshold(engine):
    """The threshold driven across the cycle's least leg length, near the bottom of the stance
    where the leg is flattest (its dip below a threshold just under the minimum lasts a fraction of
    a solver step): 1e-9 m below it the step is done, 1e-9 m above it the guard fires, at a state
    whose leg length is the threshold to the event tolerance; the minimum is a true minimum of
    the dense solution, the same on every engine."""
    dyn, low = dynamics(engine, paper("chls_r0")), shortest_leg(engine)
    run = simulate(dyn, apex_of("chls_r0"), 1, min_leg_length=low - 1e-9, record=True)
    assert run.fall is None and run.steps[0].min_leg_length == pytest.approx(low, abs=1e-12)
    (_, t0, t1, sol), legs = run.trajectory.segments[1], []
    for t in np.linspace(t0, t1, 20001):
        hip, foot = dyn.hip_and_foot(sol(t)[: dyn.layout.nq])
        legs.append(np.hypot(*(foot - hip)))
    assert low <= min(legs) + 1e-12 and min(legs) - low < 1e-8
    run = collapsed(engine)
    fell = run.fall
    assert fell is not None and fell.reason is hp.FallReason.LEG_COLLAPSED and fell.phase == "stance"
    hip, foot = dyn.hip_and_foot(fell.state[: dyn.layout.nq])
    assert np.hypot(*(foot - hip)) - (low + 1e-9) == pytest.approx(0.0, abs=1e-12)
    if engine != REFERENCE:
        assert low == pytest.approx(shortest_leg(REFERENCE), abs=1e-10)
        assert_same_simulation(collapsed(REFERENCE), run, 1e-10)  # the same steps and evaluations to the dip


@cache
def collapsed(engine: str) -> hp.Simulation:
    """CHLS's cycle with the collapse threshold 1e-9 m above its least leg length."""
    dyn = dynamics(engine, paper("chls_r0"))
    return simulate(dyn, apex_of("chls_r0"), 1, min_leg_length=shortest_leg(REFERENCE) + 1e-9)


@pytest.mark.parametrize("engine", ENGINES)
def test_the_variational_equations_see_the_same_collapse(engine):
    """The variational equations walk the same phases: with the threshold 1e-9 m above the
    cycle's least leg length they stop in the collapse (at the same instant on every engine), 1e-9
    m below it they give the monodromy."""
    from hopper_pin.hybrid.variational import variational_monodromy

    dyn, low = dynamics(engine, paper("chls_r0")), shortest_leg(REFERENCE)
    fell = variational_monodromy(dyn, apex_of("chls_r0"), min_leg_length=low + 1e-9)
    assert fell.fall is not None and fell.fall.reason is hp.FallReason.LEG_COLLAPSED and fell.matrix is None
    done = variational_monodromy(dyn, apex_of("chls_r0"), min_leg_length=low - 1e-9)
    assert done.fall is None and done.matrix.shape == (6, 6)
    if engine != REFERENCE:
        reference = variational_monodromy(
            dynamics(REFERENCE, paper("chls_r0")), apex_of("chls_r0"), min_leg_length=low + 1e-9
        )
        assert fell.fall.t == pytest.approx(reference.fall.t, abs=1e-9)
