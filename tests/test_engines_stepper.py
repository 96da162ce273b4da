"""The engine contract's steppers (``hybrid.Stepper``): the parts of a step the controller loop
runs, from a phase to an event, the section or a fall, on every engine alike."""

from __future__ import annotations

from functools import cache

import numpy as np
import pytest
from engine_cases import CORES, ENGINES, REFERENCE, apex_of, dynamics, paper

import hopper_pin as hp
from hopper_pin.hybrid import MAX_PHASE_EVALUATIONS, EventKind, TableWalk, collapsed_leg_length

CASE = "chls_r0"


def stepper(engine: str, max_phase_time: float = 5.0) -> hp.hybrid.Stepper:
    """The stepper of ``engine`` for CHLS at the default tolerances."""
    hopper = paper(CASE)
    dyn = dynamics(engine, hopper)
    limits = {
        "rtol": 1e-8, "atol": 1e-10, "max_phase_time": max_phase_time, "leg_min": collapsed_leg_length(hopper),
    }  # fmt: skip
    if engine == REFERENCE:
        return TableWalk(
            dyn, limits["leg_min"], rtol=limits["rtol"], atol=limits["atol"], method="DOP853", record=False,
            max_phase_time=max_phase_time, max_phase_evaluations=MAX_PHASE_EVALUATIONS, max_phase_seconds=None,
        )  # fmt: skip
    return dyn.engine.stepper(**limits, max_calls=MAX_PHASE_EVALUATIONS)


def start() -> np.ndarray:
    return paper(CASE).layout.full(apex_of(CASE))


@cache
def parts(engine: str) -> dict[str, hp.hybrid.Part]:
    """The parts each test looks at, run once per engine."""
    s, y = stepper(engine), start()
    to_touchdown = s.run(None, 0.0, y, EventKind.TOUCHDOWN)
    td = to_touchdown.events[-1]
    lowered = y.copy()
    lowered[1] -= 0.1  # the foot below the ground at the apex (the swinging leg lifts it in the descent)
    return {
        "step": s.run(None, 0.0, y, None),
        "to_touchdown": to_touchdown,
        "to_apex": s.run(None, 0.0, y, EventKind.APEX),
        "bottom": s.run("compression", td.t, td.after, EventKind.BOTTOM),
        "timeout": stepper(engine, max_phase_time=0.18).run("stance", td.t, td.after, None),
        "lowered_at_apex": s.run(None, 0.0, lowered, None),
        "lowered_descent": s.run("descent", 0.0, lowered, None),
    }


@pytest.mark.parametrize("engine", ENGINES)
def test_a_part_ends_where_it_is_asked_to(engine):
    p = parts(engine)
    assert [e.kind for e in p["step"].events] == [EventKind.TOUCHDOWN, EventKind.LIFTOFF, EventKind.APEX]
    assert p["step"].step_done and p["step"].fall is None and np.isfinite(p["step"].min_leg_length)
    assert [e.kind for e in p["to_touchdown"].events] == [EventKind.TOUCHDOWN]
    assert not p["to_touchdown"].step_done and p["to_touchdown"].min_leg_length == np.inf
    np.testing.assert_array_equal(p["to_touchdown"].y, p["to_touchdown"].events[-1].after)
    assert (
        p["to_apex"].step_done and p["to_apex"].events[-1].kind is EventKind.APEX
    )  # the stop is the section
    assert [e.kind for e in p["bottom"].events] == [EventKind.BOTTOM] and not p["bottom"].step_done
    zdot = paper(CASE).layout.zdot
    assert p["bottom"].y[zdot] == pytest.approx(0.0, abs=1e-8)  # the guard: zdot up through 0
    assert 0.0 < p["bottom"].min_leg_length < paper(CASE).rest_leg_length


@pytest.mark.parametrize("engine", ENGINES)
def test_falls_in_a_part_and_the_checks_at_the_apex(engine):
    """A part that times out in the ascent keeps the events and the least leg length of the stance
    it finished; the checks at the apex run where a step begins at the section, not at a part that
    starts in the descent."""
    timeout = parts(engine)["timeout"]
    assert timeout.fall.reason is hp.FallReason.NO_APEX and "within 0.18 s" in timeout.fall.message
    assert [e.kind for e in timeout.events] == [EventKind.LIFTOFF]
    assert 0.0 < timeout.min_leg_length < paper(CASE).rest_leg_length
    at_apex, descent = parts(engine)["lowered_at_apex"], parts(engine)["lowered_descent"]
    assert at_apex.fall.reason is hp.FallReason.NO_TOUCHDOWN and not at_apex.events
    assert at_apex.fall.message == "foot at or below the ground at apex"
    assert descent.fall is None and descent.events[0].kind is EventKind.TOUCHDOWN


@pytest.mark.parametrize("engine", CORES)
def test_the_parts_are_the_reference_parts(engine):
    for name, ref in parts(REFERENCE).items():
        got = parts(engine)[name]
        assert [e.kind for e in got.events] == [e.kind for e in ref.events], name
        for a, b in zip(got.events, ref.events):
            assert a.t == pytest.approx(b.t, abs=1e-10)
            np.testing.assert_allclose(a.after, b.after, rtol=0, atol=1e-9)
        assert got.step_done == ref.step_done and got.t == pytest.approx(ref.t, abs=1e-10), name
        assert got.min_leg_length == pytest.approx(ref.min_leg_length, abs=1e-10), name
        assert (got.fall is None) == (ref.fall is None), name
        if ref.fall is not None:
            assert got.fall.reason is ref.fall.reason and got.fall.message == ref.fall.message, name
