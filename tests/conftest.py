import contextlib
import io
from dataclasses import dataclass

import numpy as np
import pytest

import hopper_pin as hp


@pytest.fixture(scope="session")
def models():
    """Every bundled model, loaded once."""
    return {name: hp.load(name) for name in ("chls", "chcs", "utls", "utcs", "utes")}


@pytest.fixture
def rng():
    return np.random.default_rng(20210530)


def random_state(rng, l_range=(0.25, 0.6)):
    q = rng.uniform(-1.0, 1.0, 5)
    q[4] = rng.uniform(*l_range)
    v = rng.normal(scale=3.0, size=5)
    return q, v


def assert_terms_agree(a, b, rng, samples=20):
    """Two dynamics implementations give the same M, h, J, Jdot v, contact point, energies and
    flight accelerations at random states (1e-10)."""
    tau = np.array([0.0, 0.0, 0.0, 1.5, -20.0])
    for _ in range(samples):
        q, v = random_state(rng)
        np.testing.assert_allclose(a.mass_matrix(q), b.mass_matrix(q), atol=1e-10, rtol=0)
        np.testing.assert_allclose(a.bias(q, v), b.bias(q, v), atol=1e-10, rtol=0)
        np.testing.assert_allclose(a.contact_jacobian(q), b.contact_jacobian(q), atol=1e-10, rtol=0)
        np.testing.assert_allclose(a.contact_drift(q, v), b.contact_drift(q, v), atol=1e-10, rtol=0)
        np.testing.assert_allclose(a.contact_point(q), b.contact_point(q), atol=1e-12, rtol=0)
        assert abs(a.kinetic_energy(q, v) - b.kinetic_energy(q, v)) < 1e-10
        assert abs(a.gravity_energy(q) - b.gravity_energy(q)) < 1e-10
        v[list(a.layout.held)] = 0.0
        q[list(a.layout.held)] = a.layout.rest
        np.testing.assert_allclose(a.flight_qdd(q, v, tau), b.flight_qdd(q, v, tau), atol=1e-9)


@dataclass
class CliRun:
    returncode: int
    stdout: str
    stderr: str


def run_cli(*args: str) -> CliRun:
    """``hopper ARGS...`` in this process (stdout and stderr captured), as a subprocess would see it."""
    from hopper_pin.cli.command import main

    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(list(args))
    return CliRun(code, out.getvalue(), err.getvalue())
