"""One physics contract for every engine that runs the hybrid system: the Python path, the
compiled core on direct Pinocchio calls and the core on generated code. On each of the paper's
five models (both feet; CHCS with its 5 cm foot only), two steps from the model's stored guess must satisfy, on each engine:

- the event conditions: at touchdown the foot sphere touches the ground, at liftoff the vertical
  ground force is zero, at apex the vertical speed is zero;
- the impact: ``M (v+ - v-) = J^T Lambda`` with the reported impulse, ``J v+ = 0`` after it, and
  energy lost, not gained;
- energy: conserved by each flight and each stance (event to event), lost at liftoff by exactly
  the held leg's spring energy;
- the step's bookkeeping: the apex state is the section of the state at the apex event.

An engine that cannot run on this machine is skipped, unless HOPPER_REQUIRE_COMPILED is set (as
CI sets it).
"""

from __future__ import annotations

import os

import numpy as np
import pytest

import hopper_pin as hp
from hopper_pin.dynamics import PinocchioDynamics, impact, stance_solution
from hopper_pin.engine import CompiledDynamics, GeneratedDynamics, generated_unavailable, unavailable
from hopper_pin.hybrid import EventKind, simulate

CASES = [
    (name, r)
    for name in ("chls", "chcs", "utls", "utcs", "utes")
    for r in (0.0, 0.05)
    if (name, r) != ("chcs", 0.0)
]
"""The paper's models with a point foot and with a 5 cm foot (CHCS has its cycle only with the
latter, and stores no start for the point foot)."""
EVENT = 1e-8
"""Event conditions hold to this (m, N or m/s): the guards are located on the dense output."""
ENERGY = 1e-7
"""Energy is conserved within a phase to this, relative, at the default tolerances."""


def _engines() -> list:
    why = {"compiled": unavailable(), "generated": unavailable() or generated_unavailable()}
    out = [pytest.param(PinocchioDynamics, id="python")]
    for name, cls in (("compiled", CompiledDynamics), ("generated", GeneratedDynamics)):
        if why[name] is not None and os.environ.get("HOPPER_REQUIRE_COMPILED"):
            raise RuntimeError(f"HOPPER_REQUIRE_COMPILED is set but {why[name]}")
        out.append(
            pytest.param(cls, id=name, marks=pytest.mark.skipif(why[name] is not None, reason=str(why[name])))
        )
    return out


@pytest.fixture(scope="module", params=CASES, ids=[f"{n}_r{r}" for n, r in CASES])
def hopper(request) -> hp.Hopper:
    name, radius = request.param
    return hp.load(name, overrides={"foot.radius": radius})


@pytest.mark.parametrize("engine", _engines())
def test_every_engine_keeps_the_physics_contract(engine, hopper):
    dyn = engine(hopper)
    reference = PinocchioDynamics(hopper)  # the terms the checks use, the same on every engine
    n = hopper.layout.nq
    sim = simulate(dyn, hopper.guess, 2)
    assert len(sim.steps) >= 1, sim.message
    radius, zdot = hopper.foot.radius, hopper.layout.names.index("zdot")
    for ev in sim.events:
        q, v = ev.before[:n], ev.before[n:]
        if ev.kind is EventKind.TOUCHDOWN:
            assert reference.foot_position(q)[1] - radius == pytest.approx(0.0, abs=EVENT)
            M, J = reference.mass_matrix(q), reference.contact_jacobian(q)
            v_plus, impulse = impact(M, J, v)
            np.testing.assert_allclose(ev.after[n:], v_plus, rtol=0, atol=1e-9)
            np.testing.assert_allclose(M @ (ev.after[n:] - v), J.T @ ev.impulse, rtol=0, atol=1e-9)
            np.testing.assert_allclose(ev.impulse, impulse, rtol=0, atol=1e-9)
            assert np.abs(J @ ev.after[n:]).max() < 1e-9
            assert ev.energy_change <= 1e-9
        elif ev.kind is EventKind.LIFTOFF:
            assert stance_solution(reference, q, v)[1][1] == pytest.approx(0.0, abs=EVENT)
            held = [s for s in hopper.springs if s.index in hopper.layout.held]
            stored = sum(s.energy(q[s.index]) - s.energy(ev.after[s.index]) for s in held)
            assert ev.energy_change == pytest.approx(-stored, abs=1e-9)
        elif ev.kind is EventKind.APEX:
            assert ev.before[zdot] == pytest.approx(0.0, abs=EVENT)
    for before, after in zip(sim.events, sim.events[1:]):  # a phase from one event to the next
        assert after.energy_before == pytest.approx(before.energy_after, rel=ENERGY)
    for k, step in enumerate(sim.steps):
        np.testing.assert_array_equal(sim.apexes[k + 1], step.apex_after)
        np.testing.assert_allclose(step.apex_after, hopper.layout.section(step.apex.after), rtol=0, atol=0)
