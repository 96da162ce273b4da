"""What the engine contract (``test_engines*.py``) runs on: the engines by name, the models and
their starts, and the comparison of two simulations.

The engines are the Python path (``python``, the reference), the compiled core on direct
Pinocchio calls (``compiled``) and the core on generated code (``generated``). An engine that
cannot run on this machine is skipped, unless HOPPER_REQUIRE_COMPILED is set (as CI sets it):
then the tests do not even collect.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pytest

import hopper_pin as hp
from hopper_pin.model import files

ROOT = Path(__file__).resolve().parent.parent
REGRESSION = json.loads((Path(__file__).parent / "data" / "regression_paper.json").read_text())["cases"]
CASES = [k for k, v in REGRESSION.items() if v is not None]
"""The paper's five models with both feet (``chls_r0`` .. ``utes_r0.05``) that have a cycle."""
EXAMPLES = [p for p in sorted((ROOT / "robots" / "examples").glob("*.urdf")) if not files.read(p).is_body]
"""The example hoppers (the bodies with several feet have tests of their own)."""

REFERENCE = "python"
"""The engine the others are held to."""


def why_not(name: str) -> str | None:
    """Why the engine ``name`` cannot run here (None: it can)."""
    if name == "python":
        return None
    why = hp.engine.unavailable()
    if name == "generated":
        why = why or hp.engine.generated_unavailable()
    return why


def _params(names: tuple[str, ...]) -> list:
    out = []
    for name in names:
        why = why_not(name)
        if why is not None and os.environ.get("HOPPER_REQUIRE_COMPILED"):
            raise RuntimeError(f"HOPPER_REQUIRE_COMPILED is set but {why}")
        out.append(pytest.param(name, id=name, marks=pytest.mark.skipif(why is not None, reason=str(why))))
    return out


ENGINES = _params(("python", "compiled", "generated"))
"""Every engine: for what each must do on its own (physics, falls, refusals)."""
CORES = _params(("compiled", "generated"))
"""The engines held to the reference's results (the reference against itself checks nothing)."""
BODY_CORES = _params(("compiled",))
"""The engines of bodies with several feet held to the reference's (the generated tier is the hoppers')."""


def dynamics(engine: str, hopper: hp.Hopper):
    """The dynamics object of ``engine`` for ``hopper`` (``generated``: checked to run on generated
    code, so that a fallback to direct calls cannot pass for it)."""
    dyn = hp.engine.backend(engine)(hopper)
    if engine == "generated":
        assert dyn.generated, "the generated engine runs on direct calls"
    return dyn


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


def apex_of(case: str) -> np.ndarray:
    """The stored apex of a paper case (``regression_paper.json``)."""
    return np.array(REGRESSION[case]["apex"])


def robots():
    yield from ((case, paper(case)) for case in CASES)
    yield from ((path.stem, hp.load(path)) for path in EXAMPLES)


ROBOTS = list(robots())
"""The paper's cases and the example robots, loaded once: (name, hopper)."""


def random_states(hopper: hp.Hopper, rng: np.random.Generator, count: int):
    layout = hopper.layout
    for _ in range(count):
        q = rng.uniform(-0.6, 0.6, layout.nq)
        q[1] = rng.uniform(0.8, 1.2)
        for i, r in zip(layout.held, layout.rest):
            q[i] = r * rng.uniform(0.6, 1.0)
        yield np.concatenate((q, rng.normal(scale=2.0, size=layout.nq)))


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


class Inputs:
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
    "a spring's rest at apex": lambda h: Inputs(lambda k: {"hip.rest": 0.002 * k}),
    "a held joint's rest (the flight model locked again)": lambda h: Inputs(
        lambda k: {"leg.rest": 0.5 + 1e-3 * k}
    ),
    "rests at apex and at touchdown": lambda h: Inputs(
        lambda k: {"hip.rest": 1e-3 * k, "leg.rest": 0.5 - 5e-4 * k}, lambda k: {"hip.rest": 3e-3}
    ),
    "rests at apex, at touchdown and at the bottom": lambda h: Inputs(
        lambda k: {"hip.rest": 1e-3 * k, "leg.rest": 0.5},
        lambda k: {"hip.rest": 3e-3},
        lambda k: {"leg.rest": 0.5 + 2e-3 * (k + 1)},
    ),
    "another parameter (a model of its own)": lambda h: Inputs(
        lambda k: {"hip.stiffness": h.value("hip.stiffness") * (1 + 0.01 * k)}
    ),
}
"""Controllers that change the model at apexes, at touchdown and at the bottom of the stance."""
