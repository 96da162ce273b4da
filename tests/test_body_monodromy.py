"""The exact derivative of a body's stride map: every piece (flows, impacts, holds, guards, the
energy) against central differences, the whole map's Jacobian against central differences of the
map on every example body, the map's derivative on both sides of near-simultaneous touchdowns,
and Newton's quadratic convergence with it."""

from __future__ import annotations

import itertools
import json
from pathlib import Path

import numpy as np
import pytest

from hopper_pin.cli import main
from hopper_pin.dynamics.contact_derivatives import ContactDerivatives
from hopper_pin.dynamics.contacts import ContactDynamics
from hopper_pin.gaits.body_gaits import find_body_gait
from hopper_pin.gaits.body_starts import search_start
from hopper_pin.hybrid.sections import Section, Symmetry
from hopper_pin.maps.poincare import central_jacobian
from hopper_pin.maps.stride_map import BodySection, StrideMap
from hopper_pin.model.body import load_body

EXAMPLES = Path(__file__).resolve().parent.parent / "robots" / "examples"
BODIES = ("compass_gait", "simplest_walker", "slip_biped", "bounding_quadruped")


def central(f, y: np.ndarray, h: float = 1e-6) -> np.ndarray:
    cols = []
    for i in range(len(y)):
        e = np.zeros(len(y))
        e[i] = h
        cols.append((np.asarray(f(y + e)) - np.asarray(f(y - e))) / (2 * h))
    return np.column_stack(cols)


def relative(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.abs(a - b).max() / max(1.0, np.abs(b).max()))


def stored_map(name: str) -> tuple[StrideMap, np.ndarray]:
    body = load_body(EXAMPLES / f"{name}.urdf")
    start = search_start(body)
    gait = find_body_gait(body, start.guess, section=start.section, mode=start.mode, fix=start.fix,
                          symmetry=start.symmetry, monodromy=False)  # fmt: skip
    assert gait.success
    symmetry = None if start.symmetry is None else Symmetry.parse(start.symmetry, body)
    layout = BodySection(body, Section.parse(start.section, body), start.mode)
    return StrideMap(layout, symmetry=symmetry), gait.x


@pytest.mark.parametrize("name", BODIES)
def test_every_piece_of_a_bodys_derivative_agrees_with_central_differences(name):
    body = load_body(EXAMPLES / f"{name}.urdf")
    dyn, rng = ContactDynamics(body), np.random.default_rng(3)
    der, n = ContactDerivatives(dyn), body.nq
    q = np.zeros(n)
    for s in body.springs:
        q[s.index] = s.rest
    q[1] = 1.0
    y = np.concatenate((q + 0.1 * rng.standard_normal(n), rng.standard_normal(n)))
    assert relative(der.energy_gradient(y), central(dyn.energy, y)[0]) < 1e-7
    for k in range(len(body.feet) + 1):
        for feet in itertools.combinations(body.foot_names, k):
            mode = frozenset(feet)
            held = dyn.hold(y, mode)
            H = der.hold_jacobian(y, mode)
            assert relative(H, central(lambda z, m=mode: dyn.hold(z, m), y)) < 1e-7
            # the flow of held states: its Jacobian composed with the hold's
            flow = central(lambda z, m=mode: der.flow(dyn.hold(z, m), m), y)
            assert relative(der.flow_jacobian(held, mode) @ H, flow) < 1e-6, sorted(mode)
            if mode:
                forces = central(lambda z, m=mode: dyn.solve(dyn.hold(z, m), m)[1], y)
                assert relative(der.mode_terms(held, mode)[3] @ H, forces) < 1e-6
                impact = central(lambda z, f=feet: dyn.impact(z, f)[0], held)
                assert relative(der.impact_jacobian(held, feet), impact) < 1e-6
    for k, foot in enumerate(body.foot_names):
        height = central(lambda z, k=k: dyn.points(z[:n])[0][k, 1], y)[0]
        assert relative(der.height_gradient(y, foot), height) < 1e-7
        lead = central(lambda z, k=k: z[0] - dyn.points(z[:n])[1][k, 0], y)[0]
        assert relative(der.midstance_gradient(y, foot), lead) < 1e-7


@pytest.mark.parametrize("name", BODIES)
def test_the_exact_monodromy_agrees_with_central_differences_of_the_map(name):
    P, x = stored_map(name)
    exact = P.jacobian(x)
    differences, _ = central_jacobian(P, x, [1e-6 * max(1.0, abs(v)) for v in x])
    assert exact.shape == (len(x), len(x))
    assert relative(exact, differences) < 1e-6
    mu, nu = np.linalg.eigvals(exact), np.linalg.eigvals(differences)
    big = lambda m: np.sort_complex(m[np.abs(m) > 1e-3])  # noqa: E731
    assert np.allclose(big(mu), big(nu), atol=1e-6)


def test_the_pronks_derivative_is_the_same_whichever_foot_lands_first():
    """Both feet of the pronk land together (within TOUCH_TOLERANCE); a pitch rate at the apex
    decides which lands first. The exact column (the touchdowns in turn) matches the one-sided
    differences on both sides: the map is continuously differentiable across the order."""
    P, x = stored_map("bounding_quadruped")
    names = P.section.names
    column = P.jacobian(x)[:, names.index("thetadot")]
    h, i = 1e-6, names.index("thetadot")
    e = np.zeros(len(x))
    e[i] = h
    ahead, behind = (P(x + e) - P(x)) / h, (P(x) - P(x - e)) / h
    firsts = set()
    for sign in (1.0, -1.0):
        stride = P.stride(x + sign * e)
        firsts.add(next(ev.feet for ev in stride.events if ev.kind == "touchdown"))
    assert firsts == {("front",), ("back",)}, "the two sides of the pitch rate land a different foot first"
    assert relative(ahead, column) < 1e-4 and relative(behind, column) < 1e-4


def test_newton_converges_quadratically_with_the_exact_jacobian():
    body = load_body(EXAMPLES / "compass_gait.urdf")
    start = search_start(body)
    runs = {
        method: find_body_gait(
            body,
            start.guess * (1 + 3e-3),
            section=start.section,
            mode=start.mode,
            fix=start.fix,
            symmetry=start.symmetry,
            method=method,
        )  # fmt: skip
        for method in ("variational", "fd")
    }
    exact = runs["variational"]
    assert exact.success and exact.method == "variational" and runs["fd"].method == "fd"
    r = exact.residuals
    steps = [(a, b) for a, b in zip(r, r[1:]) if a > 1e-8]
    assert steps and all(b <= 10.0 * a**2 for a, b in steps), r
    assert np.abs(exact.x - runs["fd"].x).max() < 1e-9
    assert exact.nfev < runs["fd"].nfev


def test_find_gait_on_a_body_says_how_its_monodromy_was_computed(tmp_path, capsys):
    urdf = str(EXAMPLES / "compass_gait.urdf")
    out = {}
    for method in ("variational", "fd"):
        path = tmp_path / f"{method}.json"
        assert main(["find-gait", "--urdf", urdf, "--monodromy", method, "--json", str(path)]) == 0
        out[method] = json.loads(path.read_text())
    text = capsys.readouterr().out
    assert "monodromy: variational equations" in text and "monodromy: central differences" in text
    assert out["variational"]["monodromy_method"] == "variational" and out["fd"]["monodromy_method"] == "fd"
    exact, differences = (np.array(out[m]["monodromy"]) for m in ("variational", "fd"))
    assert relative(exact, differences) < 1e-6


def test_a_touchdown_section_whose_feet_land_together_has_no_monodromy_and_says_why():
    """The pronk's both feet land together: on a touchdown section there the map is defined on
    one side of their order only, so it has no derivative, and the search's report says so."""
    P, x = stored_map("bounding_quadruped")
    touchdown = next(e for e in P.stride(x).events if e.kind == "touchdown")
    assert set(touchdown.feet) == {"front", "back"}
    body = P.body
    layout = BodySection(body, Section.parse("touchdown:front", body), frozenset({"front", "back"}))
    Q = StrideMap(layout)
    assert Q.jacobian(layout.reduce(touchdown.after)) is None
    assert "touching down together" in Q.jacobian_issue
    gait = find_body_gait(body, layout.reduce(touchdown.after), section="touchdown:front",
                          mode=frozenset({"front", "back"}), fix={"xdot": 1.5})  # fmt: skip
    assert gait.multipliers is None and "no monodromy" in gait.message
