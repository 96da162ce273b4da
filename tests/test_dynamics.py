"""Pinocchio's terms against the hand-derived expressions, KKT, impact and springs."""

import numpy as np
import pytest
from conftest import assert_terms_agree, random_state

import hopper_pin as hp
from hopper_pin.dynamics.closed_form_reference import ClosedFormDynamics
from hopper_pin.dynamics.terms import PinocchioDynamics, energy, impact, spring_forces, stance_accelerations
from hopper_pin.model.springs import LAWS, Spring


@pytest.mark.parametrize("d", [0.0, 0.2])
@pytest.mark.parametrize("radius", [0.0, 0.05])
def test_pinocchio_matches_closed_form(d, radius, rng):
    hopper = hp.load("chls", overrides={"d": d, "foot.radius": radius})
    assert_terms_agree(PinocchioDynamics(hopper), ClosedFormDynamics(hopper), rng, samples=25)


def test_jacobian_and_drift_are_derivatives_of_the_contact_point(rng):
    """J = dc/dq and gamma = Jdot v, checked by finite differences of Pinocchio's own c(q)."""
    dyn = PinocchioDynamics(hp.load("utcs", overrides={"foot.radius": 0.05}))
    q, v = random_state(rng)
    h = 1e-6
    J_fd = np.column_stack(
        [(dyn.contact_point(q + h * e) - dyn.contact_point(q - h * e)) / (2 * h) for e in np.eye(5)]
    )
    np.testing.assert_allclose(dyn.contact_jacobian(q), J_fd, atol=1e-8)
    Jdot_v = (dyn.contact_jacobian(q + h * v) - dyn.contact_jacobian(q - h * v)) @ v / (2 * h)
    np.testing.assert_allclose(dyn.contact_drift(q, v), Jdot_v, atol=1e-6)


def test_stance_kkt_satisfies_dynamics_and_constraint(models, rng):
    dyn = PinocchioDynamics(models["utcs"])
    for _ in range(10):
        q, v = random_state(rng)
        M, h, J, gamma = dyn.stance_terms(q, v)
        tau = spring_forces(dyn, q)
        qdd, lam = stance_accelerations(M, h, tau, J, gamma)
        np.testing.assert_allclose(M @ qdd + h, tau + J.T @ lam, atol=1e-9)
        np.testing.assert_allclose(J @ qdd + gamma, 0.0, atol=1e-9)
        # massless foot: the leg spring force is carried by the ground force along the leg
        psi = q[2] + q[3]
        along = lam @ np.array([np.sin(psi), -np.cos(psi)])
        assert tau[4] + along == pytest.approx(0.0, abs=1e-9)


def test_impact_momentum_zero_foot_velocity_and_energy(models, rng):
    for name in ("chls", "utes"):
        dyn = PinocchioDynamics(models[name])
        for _ in range(20):
            q, v = random_state(rng)
            v[4] = 0.0  # flight: the leg does not slide
            M, _, J, _ = dyn.stance_terms(q, v)
            v_plus, impulse = impact(M, J, v)
            np.testing.assert_allclose(J @ v_plus, 0.0, atol=1e-10)
            np.testing.assert_allclose(M @ (v_plus - v), J.T @ impulse, atol=1e-10)
            psi = q[2] + q[3]
            assert impulse @ np.array([np.sin(psi), -np.cos(psi)]) == pytest.approx(0.0, abs=1e-10)
            assert dyn.kinetic_energy(q, v_plus) <= dyn.kinetic_energy(q, v) + 1e-12


@pytest.mark.parametrize("law", list(LAWS))
def test_spring_force_is_minus_gradient_of_potential(law):
    s = Spring("hip", LAWS[law], 7.0, 0.1)
    for q in np.linspace(-1.2, 1.2, 13):
        h = 1e-6
        assert s.force(q) == pytest.approx(-(s.energy(q + h) - s.energy(q - h)) / (2 * h), rel=1e-6, abs=1e-8)
    assert s.energy(0.1) == 0.0 and s.force(0.1) == 0.0


def test_spring_formulas_follow_design():
    k, d = 3.0, 0.4  # d = rest - q
    assert LAWS["linear"].force(d, k) == pytest.approx(k * d)
    assert LAWS["cubic"].force(d, k) == pytest.approx(k * d**3)
    assert LAWS["exponential"].force(d, k) == pytest.approx(k * (np.exp(d) - np.exp(-d)))


def test_energy_split(models):
    dyn = PinocchioDynamics(models["utcs"])
    q = np.array([0.3, 0.9, 0.1, -0.3, 0.45])
    v = np.array([5.0, 0.2, -0.5, 7.0, 0.1])
    e = energy(dyn, q, v)
    assert e.gravity == pytest.approx(12.0 * 9.81 * 0.9)
    springs = dict(e.springs)
    assert springs["hip"] == pytest.approx(0.25 * 10.0 * 0.3**4)
    assert springs["leg"] == pytest.approx(0.5 * 3000.0 * 0.05**2)
    assert e.kinetic == pytest.approx(
        0.5 * 12.0 * (5.0**2 + 0.2**2) + 0.5 * 0.5 * 0.5**2 + 0.5 * 0.11 * 6.5**2
    )


@pytest.mark.parametrize("name", ["chls", "utes"])
def test_flight_aba_on_locked_leg_equals_the_mass_matrix_solve(models, name, rng):
    from hopper_pin.dynamics.terms import flight_accelerations

    dyn = PinocchioDynamics(models[name])
    for _ in range(10):
        q, v = random_state(rng)
        q[4], v[4] = 0.5, 0.0
        tau = spring_forces(dyn, q)
        expected = flight_accelerations(dyn.mass_matrix(q), dyn.bias(q, v), tau, slice(0, 4))
        qdd = dyn.flight_qdd(q, v, tau)
        np.testing.assert_allclose(qdd, expected, atol=1e-10)
        # Newton-Euler on the moving coordinates: their rows of M qdd + h = tau hold
        np.testing.assert_allclose((dyn.mass_matrix(q) @ qdd + dyn.bias(q, v) - tau)[:4], 0.0, atol=1e-9)


def test_flight_falls_back_to_the_mass_matrix_when_the_leg_cannot_be_locked(tmp_path, models, rng):
    """Pinocchio refuses to lock a joint whose name a link shares; flight then solves with M."""
    text = (hp.model.files.robots_dir() / "chls.urdf").read_text().replace("upper_leg", "leg")
    path = tmp_path / "same_names.urdf"
    path.write_text(text)
    fallback, normal = PinocchioDynamics(hp.load(path)), PinocchioDynamics(models["chls"])
    assert fallback.flight_model is None and normal.flight_model is not None
    q, v = random_state(rng)
    q[4], v[4] = 0.5, 0.0
    tau = spring_forces(normal, q)
    np.testing.assert_allclose(fallback.flight_qdd(q, v, tau), normal.flight_qdd(q, v, tau), atol=1e-10)
