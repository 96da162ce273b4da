"""The engine contract for bodies with several feet: the compiled core's strides
(``engine/compiled_strides.py``) against the Python path's on every example body (the same
events, times, states and dense output to round-off), the guards the core evaluates against the
Python guards they encode, the flows, the falls, and the gaits found on each."""

from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np
import pytest
from engine_cases import BODY_CORES

from hopper_pin.cli import main
from hopper_pin.gaits.body_gaits import find_body_gait
from hopper_pin.gaits.body_starts import search_start
from hopper_pin.hybrid.sections import Section, Symmetry
from hopper_pin.maps.stride_map import BodySection, StrideMap
from hopper_pin.model.body import load_body

EXAMPLES = Path(__file__).resolve().parent.parent / "robots" / "examples"
BODIES = ("compass_gait", "simplest_walker", "slip_biped", "bounding_quadruped")


def maps(name: str, engine: str, record: bool = False):
    body = load_body(EXAMPLES / f"{name}.urdf")
    start = search_start(body)
    layout = BodySection(body, Section.parse(start.section, body), start.mode)
    sym = None if start.symmetry is None else Symmetry.parse(start.symmetry, body)
    P = StrideMap(layout, symmetry=sym, record=record, backend="python")
    Q = StrideMap(layout, symmetry=sym, record=record, backend=engine)
    return body, start, P, Q


@pytest.mark.parametrize("engine", BODY_CORES)
@pytest.mark.parametrize("name", BODIES)
def test_a_stride_on_the_core_is_the_python_paths(name, engine):
    _, start, P, Q = maps(name, engine, record=True)
    a, b = P.stride(start.guess), Q.stride(start.guess)
    assert a.fall is None and b.fall is None
    assert [(e.kind, e.feet, e.mode, e.released) for e in a.events] == [
        (e.kind, e.feet, e.mode, e.released) for e in b.events
    ]
    for e, f in zip(a.events, b.events):
        assert abs(e.t - f.t) < 1e-12
        assert np.abs(e.before - f.before).max() < 1e-10 and np.abs(e.after - f.after).max() < 1e-10
    assert np.abs(a.y1 - b.y1).max() < 1e-10
    assert [m for m, _ in a.pieces] == [m for m, _ in b.pieces]
    for (_, pa), (_, pb) in zip(a.pieces, b.pieces):
        t = np.linspace(pa.t[0], pa.t[-1], 7)
        assert np.abs(pa.sol(t) - pb.sol(t)).max() < 1e-9
    assert np.abs(P.jacobian(start.guess) - Q.jacobian(start.guess)).max() < 1e-8


@pytest.mark.parametrize("engine", BODY_CORES)
@pytest.mark.parametrize("name", BODIES)
def test_the_cores_guards_and_flows_are_the_ones_the_python_path_writes(name, engine):
    """Every guard a mode can have (touchdown, liftoff, both kinds of ready, the sections, the
    falls), at random states, evaluated by the core from its code and by the Python guard; the
    flow and its exact Jacobian (the variational equations'), the contact forces, the impact and
    the energy of every mode alike."""
    body, _, P, Q = maps(name, engine)
    walk, core = P.walk, Q.walk
    rng = np.random.default_rng(5)
    n = body.nq
    q = np.zeros(n)
    for s in body.springs:
        q[s.index] = s.rest
    q[1] = 1.0
    feet = body.foot_names
    for k in range(len(feet) + 1):
        for down in itertools.combinations(feet, k):
            mode = frozenset(down)
            for _ in range(3):
                y = walk.dyn.hold(
                    np.concatenate((q + 0.1 * rng.standard_normal(n), rng.standard_normal(n))), mode
                )
                qdd, lam = walk.dyn.solve(y, mode)
                flow = np.concatenate((y[n:], qdd))
                assert np.allclose(core.core.flow(y, core.mask(mode)), flow, rtol=1e-11, atol=1e-11)
                # the events' systems on the core: forces, the impact pinning the mode's feet, energy
                assert np.allclose(core.dyn.solve(y, mode)[1], lam, rtol=1e-11, atol=1e-9)
                airborne = walk.dyn.hold(y, frozenset())  # a touchdown's state: held as in the flight before
                for state in (y, airborne):
                    for a, b in zip(walk.dyn.impact(state, down), core.dyn.impact(state, down)):
                        assert np.allclose(a, b, rtol=1e-11, atol=1e-11)
                assert core.dyn.energy(y) == pytest.approx(walk.dyn.energy(y), rel=1e-13, abs=1e-12)
                exact = walk.derivatives.flow_jacobian(y, mode)
                assert np.abs(core.core.flow_jacobian(y, core.mask(mode)) - exact).max() < 1e-11 * max(
                    1.0, np.abs(exact).max()
                )
                swing = {f for f in feet if f not in mode}
                guards = walk.guards(mode, True, down[0] if down else None, None, swing, y)
                guards += walk.guards(mode, True, None, None, set(), y)
                kinds = {(g.kind, g.spec[0]) for g in guards}
                for g in guards:
                    assert abs(core.guard_value(g, mode, y) - g.value(y)) <= 1e-11 * max(1.0, abs(g.value(y)))
            if mode != frozenset(feet):
                assert ("touchdown", "height") in kinds
            if mode:
                assert ("liftoff", "normal_force") in kinds


@pytest.mark.parametrize("engine", BODY_CORES)
@pytest.mark.parametrize(
    "name, changes, reason",
    [
        ("bounding_quadruped", {"z": 0.2}, "foot_below_ground"),  # the legs reach under the ground
        ("slip_biped", {"xdot": 0.2}, "base_on_ground"),  # too slow to vault over the leg
        ("compass_gait", {"xdot": 0.1}, "base_on_ground"),
    ],
)
def test_a_fall_on_the_core_is_the_python_paths(name, changes, reason, engine):
    _, start, P, Q = maps(name, engine)
    s = start.guess.copy()
    for coordinate, value in changes.items():
        s[P.section.names.index(coordinate)] = value
    a, b = P.stride(s), Q.stride(s)
    assert a.fall is not None and b.fall is not None
    assert (a.fall.reason, a.fall.mode) == (b.fall.reason, b.fall.mode) and a.fall.reason == reason
    assert abs(a.fall.t - b.fall.t) < 1e-10


@pytest.mark.parametrize("engine", BODY_CORES)
@pytest.mark.parametrize("name", ("compass_gait", "slip_biped"))
def test_the_gait_on_the_core_is_the_python_paths(name, engine):
    body = load_body(EXAMPLES / f"{name}.urdf")
    start = search_start(body)
    gaits = [
        find_body_gait(
            body,
            start.guess,
            section=start.section,
            mode=start.mode,
            fix=start.fix,
            symmetry=start.symmetry,
            backend=b,
        )  # fmt: skip
        for b in ("python", engine)
    ]
    assert all(g.success for g in gaits)
    assert np.abs(gaits[0].x - gaits[1].x).max() < 1e-9
    assert np.allclose(
        np.sort_complex(gaits[0].multipliers), np.sort_complex(gaits[1].multipliers), atol=1e-8
    )


def test_a_body_refuses_the_generated_tier_in_one_line(capsys):
    urdf = str(EXAMPLES / "compass_gait.urdf")
    assert main(["find-gait", "--urdf", urdf, "--backend", "generated"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "--backend generated" in err and "one-footed hoppers" in err
