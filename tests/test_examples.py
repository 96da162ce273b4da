"""The example robots (robots/examples), the in-place parameter changes and HopperSpec."""

import json
import pickle
import re
from pathlib import Path

import numpy as np
import pytest
from conftest import assert_terms_agree, random_state
from test_regression import FD_MULTIPLIERS

import hopper_pin as hp
from hopper_pin.cli.command import find_gait_main
from hopper_pin.dynamics.closed_form_reference import ClosedFormDynamics
from hopper_pin.dynamics.terms import PinocchioDynamics, impact
from hopper_pin.hybrid import FLIGHT, STANCE, simulate
from hopper_pin.model.varied import SPEED, Varied, split

ROOT = Path(__file__).resolve().parent.parent
EXAMPLES = ROOT / "robots" / "examples"
REGRESSION = json.loads((Path(__file__).parent / "data" / "regression_paper.json").read_text())["cases"]


@pytest.mark.parametrize("radius", [0.0, 0.05])
def test_chls_written_differently_gives_the_chls_cycle(radius):
    ref = REGRESSION[f"chls_r{radius:g}"]
    hopper = hp.load(EXAMPLES / "chls_rewritten.urdf", overrides={"foot.radius": radius})
    kinds = {j.shortname() for j in hopper.model.joints[1:]}
    assert "JointModelRevoluteUnaligned" in kinds and "JointModelPrismaticUnaligned" in kinds
    assert hopper.layout.section_names == ("z", "theta", "phi", "xdot", "thetadot", "phidot")
    result = hp.find_gait(hopper, 5.0, guess=np.array(ref["start"]), monodromy="fd", backend="python")
    fp = result.best
    np.testing.assert_allclose(fp.apex, ref["apex"], rtol=0, atol=1e-9)
    values = np.array([complex(re_, im) for re_, im in ref["eigenvalues"]])
    np.testing.assert_allclose(fp.eigen.values, values, rtol=0, atol=FD_MULTIPLIERS * np.abs(values).max())
    assert fp.steps_survived == ref["steps_survived"]


@pytest.fixture(scope="module")
def foot_mass():
    return hp.load(EXAMPLES / "chls_foot_mass.urdf")


def test_a_massive_foot_is_not_held(foot_mass):
    assert foot_mass.layout.held == ()
    assert foot_mass.layout.section_names == ("z", "theta", "phi", "l", "xdot", "thetadot", "phidot", "ldot")
    assert foot_mass.value("foot.mass") == 1.0


def test_foot_mass_pinocchio_matches_the_hand_derived_model(foot_mass, rng):
    assert_terms_agree(PinocchioDynamics(foot_mass), ClosedFormDynamics(foot_mass), rng)


START = np.array([0.7, 0.0, 0.0, 0.5, 1.0, 0.0, 1.0, 0.0])  # a slow hop that completes one step


def test_foot_mass_one_step_agrees_with_the_closed_form(foot_mass):
    a = simulate(PinocchioDynamics(foot_mass), START, 1, rtol=1e-10, atol=1e-12, record=True)
    b = simulate(ClosedFormDynamics(foot_mass), START, 1, rtol=1e-10, atol=1e-12, record=True)
    assert [e.kind for e in a.events] == [e.kind for e in b.events] and a.events
    for ea, eb in zip(a.events, b.events):
        assert ea.t == pytest.approx(eb.t, abs=1e-9)
        np.testing.assert_allclose(ea.after, eb.after, atol=1e-8)
    assert a.success and b.success
    np.testing.assert_allclose(a.apexes[-1], b.apexes[-1], atol=1e-8)


def test_foot_mass_conserves_energy_in_each_phase_and_loses_the_impulse_energy(foot_mass):
    dyn = PinocchioDynamics(foot_mass)
    sim = simulate(dyn, START, 1, record=True)
    traj = sim.trajectory
    td = next(e for e in sim.events if e.kind == "touchdown")
    for phase, mask in ((FLIGHT, traj.t < td.t), (STANCE, traj.t > td.t)):
        e = traj.energy[mask & (traj.phase == phase)]
        assert len(e) > 10 and np.ptp(e) / abs(e[0]) < 1e-7
    # the flight leg oscillates on its spring: l is not held
    flight = traj.y[(traj.t < td.t), 4]
    assert flight.max() - flight.min() > 1e-4 or abs(td.before[9]) > 1e-3
    q, v_minus = td.before[:5], td.before[5:]
    M = dyn.mass_matrix(q)
    v_plus, impulse = impact(M, dyn.contact_jacobian(q), v_minus)
    np.testing.assert_allclose(td.after[5:], v_plus, atol=1e-12)
    dv = v_plus - v_minus
    predicted = -0.5 * dv @ M @ dv  # inelastic impact with J v+ = 0 loses the kinetic energy of dv
    assert td.energy_change == pytest.approx(predicted, rel=1e-9)
    assert td.energy_change < -1.0  # the 1 kg foot's momentum is taken by the impact
    lo = next(e for e in sim.events if e.kind == "liftoff")
    assert lo.energy_change == 0.0 and np.array_equal(lo.before, lo.after)  # nothing is held: no reset


GUESSES = {
    "chls_foot_mass": ["--guess", "0.5597,0,0,0.5,5,-1.842,11,0"],
    "segmented_leg": ["--guess", "0.5597,0,0,5,-1.842,11"],
    "hip_ahead": ["--guess", "0.9289,-0.1396,-0.2760,5,-0.3942,6.553"],  # its stored guess, no scan
}


@pytest.mark.parametrize("name", ["chls_rewritten", "chls_foot_mass", "hip_ahead", "segmented_leg"])
def test_find_gait_runs_on_every_example(name, capsys):
    """Each example loads and is searched (docs/howto/urdf.md describes each)."""
    text = (EXAMPLES / f"{name}.urdf").read_text()
    first_comment = re.search(r"<!--(.*?)-->", text, re.S).group(1)
    assert len(first_comment.split()) > 15  # says what it shows
    status = find_gait_main(["--urdf", str(EXAMPLES / f"{name}.urdf"), "--quiet", *GUESSES.get(name, [])])
    out = capsys.readouterr()
    assert status == (0 if name == "chls_rewritten" else 1), out.err  # hip_ahead: not a passive cycle
    assert ("fixed point at apex" in out.out) == (name in ("chls_rewritten", "hip_ahead"))


def test_hip_ahead_numbers_in_readme():
    """docs/howto/urdf.md's example table: pitched, 0.33 J lost, 5.5 mm/s slow, eigenvalues 26.6 and -11.1."""
    hopper = hp.load(EXAMPLES / "hip_ahead.urdf")
    fp = hp.find_gait(hopper, 5.0, guess=hopper.guess).best
    theta, phi = fp.apex[1], fp.apex[2]
    assert (round(theta, 2), round(phi, 2)) == (-0.14, -0.28)
    assert round(fp.measures.energy_change, 2) == -0.33 and round(fp.measures.speed_mismatch, 4) == -0.0055
    assert tuple(np.round(fp.eigen.values[:2].real, 1)) == (26.6, -11.1)


def _edited(text: str, pairs) -> str:
    for a, b in pairs:
        assert a in text
        text = text.replace(a, b, 1)
    return text


def test_in_place_parameters_equal_an_edited_file(tmp_path, rng):
    """trunk mass, hip placement, foot mass and radius applied to the model equal a file written so."""
    base = hp.load("utcs")
    changed = base.with_parameters(
        {"trunk.mass": 10.5, "d": 0.15, "hip.x": -0.03, "foot.mass": 0.4, "foot.radius": 0.05}
    )
    text = _edited(
        base.urdf,
        [
            ('<mass value="12.0"/>', '<mass value="10.5"/>'),
            ('xyz="0 0 -0.2"', 'xyz="-0.03 0 -0.15"'),
            (
                '<link name="foot">',
                '<link name="foot"><inertial><mass value="0.4"/><inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial>',
            ),
            ('<hopper:foot link="foot" radius="0.0"/>', '<hopper:foot link="foot" radius="0.05"/>'),
        ],
    )
    path = tmp_path / "edited.urdf"
    path.write_text(text)
    reparsed = hp.load(path)
    a, b = PinocchioDynamics(changed), PinocchioDynamics(reparsed)
    assert changed.layout == reparsed.layout and changed.layout.held == ()
    for _ in range(10):
        q, v = random_state(rng)
        np.testing.assert_allclose(a.mass_matrix(q), b.mass_matrix(q), atol=1e-12)
        np.testing.assert_allclose(a.bias(q, v), b.bias(q, v), atol=1e-12)
        np.testing.assert_allclose(a.contact_jacobian(q), b.contact_jacobian(q), atol=1e-12)
        np.testing.assert_allclose(a.contact_point(q), b.contact_point(q), atol=1e-12)
    for key in ("trunk.mass", "d", "hip.x", "foot.mass", "foot.radius"):
        assert changed.value(key) == pytest.approx(reparsed.value(key), abs=1e-15)


def test_hopper_spec_is_hashable_picklable_and_rebuilds(models):
    h = models["chls"].with_parameters({"hip.stiffness": 12.5})
    spec = h.spec
    again = pickle.loads(pickle.dumps(spec))
    assert again == spec and hash(again) == hash(spec)
    assert {spec: 1}[again] == 1
    rebuilt = again.load()
    assert dict(rebuilt.values) == dict(h.values)
    assert hp.HopperSpec.from_json(json.loads(json.dumps(spec.to_json()))) == spec
    with pytest.raises(hp.HopperModelError, match="does not match its sha256"):
        hp.HopperSpec(spec.sha256, spec.urdf + " ", spec.name)


def test_registry_names_units_and_aliases(models):
    h = models["utcs"]
    reg = h.registry
    for name in (
        "trunk.mass",
        "trunk.inertia",
        "leg.inertia",
        "d",
        "hip.law",
        "hip.stiffness",
        "hip.rest",
        "leg.stiffness",
        "leg.rest",
        "foot.radius",
        "gravity",
        "foot.mass",
        "hip.x",
        "hip.z",
    ):
        assert name in reg, name
    assert reg["d"].alias_of == "hip.z" and h.value("d") == -h.value("hip.z") == 0.2
    assert h.units["hip.stiffness"] == "Nm/rad^3" and h.units["leg.stiffness"] == "N/m"
    assert h.units["leg.rest"] == "m" and h.units["hip.rest"] == "rad"
    with pytest.raises(hp.HopperModelError, match="unknown parameter 'hip.stifness'"):
        h.with_parameters({"hip.stifness": 1})
    assert "speed" not in reg and "speed" not in h.values


def test_the_speed_is_varied_on_the_section_a_parameter_on_the_model(models):
    h = models["utcs"]
    speed, stiffness, law = Varied(SPEED), Varied("hip.stiffness"), Varied("hip.law")
    assert speed.known(h) and stiffness.known(h) and not law.known(h) and not Varied("hip.stifness").known(h)
    apex = np.array(h.guess)
    apex[h.layout.index("xdot")] = 4.25
    assert speed.on_section and speed.wrt == () and speed.parameters(4.5) == {}
    assert speed.value(h, apex, 5.0) == 4.25 and speed.value(h, None, 5.0) == 5.0
    assert speed.section_speed(4.5, 5.0) == 4.5 and speed.at(h, 4.5, 5.0) == (h, 4.5)
    assert not stiffness.on_section and stiffness.wrt == ("hip.stiffness",)
    assert stiffness.value(h, apex, 5.0) == h.value("hip.stiffness")
    assert stiffness.section_speed(12.0, 5.0) == 5.0
    moved, held = stiffness.at(h, 12.0, 5.0)
    assert moved.value("hip.stiffness") == 12.0 and held == 5.0
    assert split({"speed": 4.5, "hip.stiffness": 12.0}, 5.0) == ({"hip.stiffness": 12.0}, 4.5)
    assert split({"hip.stiffness": 12.0}, 5.0) == ({"hip.stiffness": 12.0}, 5.0)
