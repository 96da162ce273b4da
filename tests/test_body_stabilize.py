"""Step-to-step control of a body's gait by inputs set at the section: the linearization (the
family, the work an input does), the laws' closed-loop multipliers against the simulated closed-loop
map, the quadruped's unstable pronk kept going by LQR where it falls passively, the loop at zero
perturbation, the measurement noise's seed, and the command."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from conftest import run_cli

from hopper_pin.control import (
    BodyInputs,
    GaitPlant,
    deadbeat_gain,
    design_gait_law,
    linearize_gait,
    run_gait_loop,
)
from hopper_pin.gaits import find_body_gait, search_start
from hopper_pin.maps.poincare import central_jacobian
from hopper_pin.model import load_body

EXAMPLES = Path(__file__).resolve().parent.parent / "robots" / "examples"
QUADRUPED = str(EXAMPLES / "bounding_quadruped.urdf")
SLIP = str(EXAMPLES / "slip_biped.urdf")
PERTURBATION = 0.01
"""rad: the pronk's start off the gait in trunk pitch at the apex (on its energy level: the trunk's
centre of mass is the pitch axis and the legs are massless)."""


def gait_of(body):
    start = search_start(body)
    return find_body_gait(body, start.guess, section=start.section, mode=start.mode, fix=start.fix,
                          symmetry=start.symmetry, monodromy=False)  # fmt: skip


@pytest.fixture(scope="module")
def pronk():
    """The quadruped's stored pronk at 1.5 m/s, linearized in the two legs' angles of attack."""
    body = load_body(QUADRUPED)
    gait = gait_of(body)
    plant = GaitPlant(body, gait, BodyInputs.parse(body, ["front.attack", "back.attack"]))
    return body, gait, plant, linearize_gait(plant)


def test_the_pronk_is_passively_unstable_and_an_attack_angle_does_no_work(pronk):
    body, gait, plant, lin = pronk
    assert gait.success and gait.gait_name == "pronk" and gait.conservative
    np.testing.assert_allclose(np.abs(lin.multipliers), [4.7434, 2.6564, 1.0, 0.2857], atol=1e-3)
    assert lin.family and lin.trivial == 0 and lin.V.shape == (4, 3)
    np.testing.assert_allclose(lin.C @ lin.V, np.eye(3), atol=1e-12)
    P = plant.at(plant.u)
    dE = P.derivatives.energy_gradient(P.start(gait.x)) @ P.start_jacobian(gait.x)
    # the energy's gradient is the family's left eigenvector, and no input moves it (to the differences' error)
    np.testing.assert_allclose(dE @ lin.A, dE, atol=1e-7 * np.abs(dE).max())
    assert np.abs(dE @ lin.B).max() < 1e-5 * np.abs(dE).max() * np.abs(lin.B).max()


def test_a_stance_legs_stiffness_at_midstance_does_work_its_attack_angle_none():
    """At the SLIP walk's midstance the stance leg is loaded: its stiffness changed there changes
    the spring's energy by 1/2 dk (l - l0)^2 at once; the swing leg's angle of attack, set in the
    air, changes nothing."""
    body = load_body(SLIP)
    gait = gait_of(body)
    stiffness = GaitPlant(body, gait, BodyInputs.parse(body, ["left_leg.stiffness,right_leg.stiffness"]))
    attack = GaitPlant(body, gait, BodyInputs.parse(body, ["left.attack,right.attack"]))

    def energy(plant, u):
        P = plant.at(np.array([u]))
        return P.dyn.energy(P.start(gait.x))

    length, rest = gait.x[gait.names.index("left_leg")], body.value("left_leg.rest")
    for dk in (-50.0, 200.0):
        added = energy(stiffness, 20000.0 + dk) - energy(stiffness, 20000.0)
        assert added == pytest.approx(0.5 * dk * (length - rest) ** 2, rel=1e-9)
    assert energy(attack, 0.36652 + 0.1) == pytest.approx(energy(attack, 0.36652), abs=1e-12)


def test_the_predicted_closed_loop_multipliers_are_the_simulated_maps(pronk):
    """Central differences of the closed-loop map ``s -> P(s; u* - K (s - s*))`` against ``A - B K``."""
    _, gait, plant, lin = pronk
    law = design_gait_law(lin, "lqr")

    def closed(s):
        P = plant.at(lin.inputs.clip(lin.u - law.K @ (s - lin.x)))
        return None if P is None else P(s)

    D, _ = central_jacobian(closed, lin.x, 1e-6)
    np.testing.assert_allclose(D, lin.A - lin.B @ law.K, atol=2e-5 * np.abs(D).max())
    mu = np.sort(np.abs(np.linalg.eigvals(D)))[::-1]
    np.testing.assert_allclose(mu, np.abs(law.multipliers), atol=1e-4)
    assert abs(np.abs(law.multipliers[0]) - 1.0) < 1e-6  # the family's 1, left where it was
    assert law.spectral_radius < 0.3 and np.all(np.abs(law.controlled) < 1.0)


def test_deadbeat_places_the_controlled_multipliers_near_zero(pronk):
    law = design_gait_law(pronk[3], "deadbeat")
    assert law.spectral_radius < 1e-3
    assert design_gait_law(pronk[3], "passive").spectral_radius == pytest.approx(4.7434, abs=1e-3)
    # where a mode is not controllable, deadbeat places the others and leaves it
    A, B = np.array([[1.2, 1.0, 0.0], [0.0, 0.3, 0.0], [0.0, 0.0, 2.0]]), np.array([[1.0], [0.0], [1.0]])
    mu = np.sort(np.abs(np.linalg.eigvals(A - B @ deadbeat_gain(A, B))))
    np.testing.assert_allclose(mu, [0.0, 0.0, 0.3], atol=1e-4)


def test_the_passive_pronk_falls_and_lqr_keeps_it_going(pronk):
    """From 0.01 rad of pitch off the gait the passive pronk pitches over within a few periods
    (its multiplier 4.74); under LQR it survives 60 periods and comes back, its state within
    1.5 times the peak the linear closed loop predicts from that start (the run follows its
    linearization: the 0.01 rad start keeps the nonlinear terms small) and back to within 1e-5."""
    _, gait, plant, lin = pronk
    start = np.zeros(len(lin.x))
    start[gait.names.index("theta")] = PERTURBATION
    passive = run_gait_loop(plant, lin, design_gait_law(lin, "passive").K, 60, perturbation=start)
    assert passive.fall is not None and passive.fall_period < 10 and passive.survived == passive.fall_period
    law = design_gait_law(lin, "lqr")
    assert np.all(np.abs(law.controlled) < 1.0)
    run = run_gait_loop(plant, lin, law.K, 60, perturbation=start)
    assert run.fall is None and run.survived == 60 and run.clipped == 0
    Acl, e, peak = lin.A - lin.B @ law.K, start.copy(), PERTURBATION
    for _ in range(60):
        e = Acl @ e
        peak = max(peak, np.abs(e).max())
    assert run.deviation.max() < 1.5 * peak
    assert run.deviation[-1] < 1e-5
    assert np.abs(run.energies - lin.energy).max() < 1e-6 and np.all(run.input_work == 0.0)


def test_at_zero_perturbation_the_loop_stays_on_the_gait(pronk):
    _, _, plant, lin = pronk
    run = run_gait_loop(plant, lin, design_gait_law(lin, "lqr").K, 8)
    assert run.fall is None
    np.testing.assert_allclose(run.inputs, np.tile(lin.u, (8, 1)), rtol=0, atol=1e-9)
    assert run.deviation.max() < 1e-8


def test_the_measurement_noise_is_seeded(pronk):
    _, _, plant, lin = pronk
    K = design_gait_law(lin, "lqr").K
    a, b, c = (run_gait_loop(plant, lin, K, 3, noise=1e-4, seed=s) for s in (1, 1, 2))
    assert np.array_equal(a.inputs, b.inputs) and not np.array_equal(a.inputs, c.inputs)
    assert np.abs(a.inputs - lin.u).max() > 1e-6  # the law reacts to what it measures


def test_stabilize_command_on_a_body(tmp_path):
    out = tmp_path / "run.json"
    r = run_cli("stabilize", "--urdf", QUADRUPED, "--input", "front.attack", "--input", "back.attack",
                "--periods", "20", "--perturb", "theta=0.01", "--measurement-noise", "1e-5", "--json", str(out))  # fmt: skip
    assert r.returncode == 0, r.stderr
    assert "20 of 20 periods" in r.stdout and "4.743" in r.stdout and "(the energy family)" in r.stdout
    data = json.loads(out.read_text(), parse_constant=lambda c: pytest.fail(f"not strict JSON: {c}"))
    assert data["kind"] == "body_stabilized" and data["controller"] == "lqr"
    assert data["run"]["survived"] == 20 and data["gait"]["names"] == ["z", "theta", "xdot", "thetadot"]
    assert max(np.hypot(*m) for m in data["controlled_multipliers"]) < 1.0
    assert data["disturbance"] == {"perturbation": {"theta": 0.01}, "measurement_noise": 1e-5, "seed": 0}
    r = run_cli("stabilize", "--urdf", SLIP, "--input", "left.attack,right.attack", "--controller", "passive",
                "--periods", "40", "--perturb", "left_hip=0.002")  # fmt: skip
    assert r.returncode == 1 and "fell in period" in r.stdout and "base_on_ground" in r.stdout, r.stdout
    r = run_cli("stabilize", "--urdf", SLIP, "--input", "left.attack,right.attack", "--periods", "40",
                "--perturb", "left_hip=0.002")  # fmt: skip
    assert r.returncode == 0 and "40 of 40 periods" in r.stdout and "0.5281, 0.5281" in r.stdout, r.stdout


@pytest.mark.parametrize(
    "args,needle",
    [
        (
            ("--urdf", QUADRUPED, "--input", "front.attack", "--hops", "5"),
            "--hops: an option of one-legged hoppers",
        ),
        (("--urdf", QUADRUPED, "--input", "front.attack", "--controller", "mpc"), "--controller mpc"),
        (("--urdf", QUADRUPED, "--input", "front.atack"), "--input 'front.atack'"),
        (("--urdf", QUADRUPED), "--input: give the inputs"),
        (("--urdf", QUADRUPED, "--input", "front.attack", "--perturb", "thta=1"), "--perturb thta"),
        (("--urdf", QUADRUPED, "--input", "front.attack", "--periods", "0"), "--periods"),
        (("--urdf", QUADRUPED, "--input", "front.attack", "--bound", "front.attack=1:0"), "--bound"),
        (
            ("--urdf", QUADRUPED, "--input", "front.attack", "--bound", "front.attack=0.5:0.6"),
            "the input's value at the gait, 0.3997, lies outside",
        ),
        (("--urdf", SLIP, "--input", "left.attack"), "which these inputs break"),
        (("--model", "chls", "--periods", "5"), "--periods: an option of bodies with several feet"),
        (("--model", "chls", "--input", "hip.rest"), "--input: an option of bodies"),
        (("--model", "chls", "--measurement-noise", "2"), "--measurement-noise: expected 0..1"),
        (("--model", "chls", "--contact", "sticky"), "--contact: invalid choice"),
    ],
)
def test_a_robots_options_are_refused_for_the_other_in_one_line(args, needle):
    r = run_cli("stabilize", *args)
    assert r.returncode == 2 and needle in r.stderr and r.stderr.count("\n") == 1, r.stderr
