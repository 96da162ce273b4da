"""Step-to-step feedback with energy inputs at touchdown and at the bottom of the stance: the
energy an input adds (against the spring law), the controlled cycle, the closed-loop multipliers (predicted against the
simulated closed-loop map), holding the energy, a run over uneven ground, the command."""

import json
from concurrent.futures import ProcessPoolExecutor

import numpy as np
import pytest
import scipy.optimize
from conftest import run_cli

import hopper_pin as hp
from hopper_pin.control import (
    ControlledCycle,
    EventState,
    LoopConditions,
    PredictiveFeedback,
    StepInputs,
    StepLinearization,
    WithinStepFeedback,
    basin,
    controlled_cycle,
    design,
    dlqr,
    feedback,
    ground_profile,
    linearize_step,
    linearized,
    passive_loop,
    recovers,
    run_closed_loop,
    step_map,
)
from hopper_pin.dynamics.terms import PinocchioDynamics
from hopper_pin.engine.compiled import backend
from hopper_pin.gaits.analysis import apex_energy
from hopper_pin.settings import DEFAULT_INPUTS

PAPER = LoopConditions("bilateral", preview=True)
"""The conditions of the laws' tests below: the paper's stance (any force) and a controller that
sees the coming ground, as the toolkit ran before its unilateral default."""


@pytest.fixture(scope="module")
def chls():
    hopper = hp.load("chls")
    gait = hp.find_gait(hopper, 5.0, analysis="fixed_point")
    inputs = StepInputs.parse(hopper, DEFAULT_INPUTS, {"hip.rest": (-0.3, 0.3), "leg.rest": (0.45, 0.55),
                                                        "hip.rest@touchdown": (-0.3, 0.3),
                                                        "leg.rest@bottom": (0.45, 0.55)})  # fmt: skip
    cycle = controlled_cycle(hopper, gait.x, inputs)
    lin = linearize_step(hopper, cycle, inputs)
    return hopper, gait, inputs, lin


class _AtTouchdown:
    def __init__(self, value):
        self.value = value

    def __call__(self, k, apex):
        return {}

    def at_touchdown(self, k, y):
        return {"hip.rest": self.value}


def test_a_rest_angle_changed_at_touchdown_adds_the_spring_energy(chls):
    """Linear hip spring: the stored energy changes by 1/2 K ((phi - d)^2 - phi^2) at once."""
    hopper, gait, _, _ = chls
    dyn = PinocchioDynamics(hopper)
    K = hopper.value("hip.stiffness")
    iphi = hopper.layout.names.index("phi")
    for delta in (-1e-3, 2e-4):
        step = hp.simulate(dyn, gait.x, 1, controller=_AtTouchdown(delta)).steps[0]
        phi = step.touchdown.after[iphi]
        assert step.injected == pytest.approx(0.5 * K * ((phi - delta) ** 2 - phi**2), abs=1e-12)
    assert hp.simulate(dyn, gait.x, 1).steps[0].injected == 0.0


class _AtBottom:
    """Sets the leg's rest length at the bottom of each stance; records the states it sees."""

    def __init__(self, value):
        self.value, self.seen = value, []

    def __call__(self, k, apex):
        return {}

    def at_bottom(self, k, y):
        self.seen.append(y.copy())
        return {"leg.rest": self.value}


def test_a_leg_rest_changed_at_the_bottom_adds_the_spring_energy(chls):
    """The bottom of the stance is where the base's zdot comes up through 0, between touchdown and
    liftoff; a rest length changed there changes the linear leg spring's energy by
    1/2 k ((l - l0')^2 - (l - l0)^2)."""
    hopper, gait, _, _ = chls
    dyn = PinocchioDynamics(hopper)
    k, l0 = hopper.value("leg.stiffness"), hopper.value("leg.rest")
    il, izd = hopper.layout.names.index("l"), hopper.layout.nq + 1
    for new in (l0 + 2e-3, l0 - 5e-4):
        hook = _AtBottom(new)
        step = hp.simulate(dyn, gait.x, 1, controller=hook).steps[0]
        (y,) = hook.seen
        assert abs(y[izd]) < 1e-10
        assert step.touchdown.t < step.liftoff.t and y[il] < step.liftoff.before[il]
        assert step.injected == pytest.approx(0.5 * k * ((y[il] - new) ** 2 - (y[il] - l0) ** 2), abs=1e-12)
        assert step.inputs == {"leg.rest": new}


def test_the_controlled_cycle_comes_back_whole(chls):
    hopper, gait, inputs, lin = chls
    cycle = lin.cycle
    assert cycle.residual < 1e-10
    again = step_map(hopper, inputs, cycle.x, cycle.u)
    assert np.abs(again - cycle.x).max() < 1e-10  # xdot included
    assert cycle.x[hopper.layout.index("xdot")] == gait.x[hopper.layout.index("xdot")]
    assert cycle.u[2] != 0.0  # the touchdown input balances the losses of the passive cycle


@pytest.mark.parametrize("kind", ["lqr", "lqr-within"])
def test_closed_loop_multipliers_match_the_simulated_closed_loop_map(chls, kind):
    """``A - B K``'s multipliers against those of the simulated closed-loop map; with the updates
    within the step (solved again at touchdown and at the bottom from the state there) the same,
    since on the linearized map each update returns LQR's own input."""
    hopper, _, inputs, lin = chls
    d = design(lin, kind)
    assert d.controllability.controllable and d.spectral_radius < 1
    assert [u.timing for u in d.updates] == ([] if kind == "lqr" else ["@touchdown", "@bottom"])
    dyn = backend()(hopper)

    def closed(x):
        sim = hp.simulate(dyn, x, 1, rtol=1e-11, atol=1e-13, controller=feedback(hopper, lin, d.law, dyn))
        return sim.apexes[-1]

    def central(h):
        cols = []
        for i in range(len(lin.cycle.x)):
            e = np.zeros(len(lin.cycle.x))
            e[i] = h
            cols.append((closed(lin.cycle.x + e) - closed(lin.cycle.x - e)) / (2 * h))
        return np.array(cols).T

    DP = (4 * central(3e-5) - central(6e-5)) / 3  # other steps than the linearization's
    simulated = np.sort(np.abs(np.linalg.eigvals(DP)))[::-1]
    predicted = np.sort(np.abs(d.multipliers))[::-1]
    assert abs(simulated[0] - predicted[0]) < 1e-6


def test_the_controller_holds_the_energy_the_passive_gait_loses(chls):
    hopper, gait, inputs, lin = chls
    dyn = PinocchioDynamics(hopper)
    d = design(lin, "lqr")
    start = lin.cycle.x.copy()
    start[hopper.layout.index("z")] += 0.002
    run = run_closed_loop(hopper, lin, d.K, np.zeros(300), start=start, conditions=PAPER)
    assert run.fall is None
    energies = [apex_energy(dyn, x) for x in run.apexes[-50:]]
    assert abs(np.mean(energies) - apex_energy(dyn, lin.cycle.x)) < 1e-6 * run.cycle_energy
    assert np.abs(run.apexes[-1] - lin.cycle.x).max() < 1e-4
    passive = hp.simulate(dyn, gait.x, 10)  # the passive gait loses energy at every hop
    assert passive.steps[-1].apex.energy_after < apex_energy(dyn, gait.x) - 1e-3


def test_lqr_keeps_chls_hopping_over_one_centimetre_ground_noise(chls):
    hopper, _, _, lin = chls
    run = run_closed_loop(
        hopper, lin, design(lin, "lqr").K, ground_profile(200, 0.01, seed=0), conditions=PAPER
    )
    assert run.fall is None and run.survived == 200
    assert run.injected_per_hop > 0  # it pays for the losses


def _linear_law(n=4, m=2, bounds=None, seed=3):
    """A predictive law on a linear step map with random (A, B), its LQR gain and cost to go."""
    rng = np.random.default_rng(seed)
    A, B = rng.normal(size=(n, n)) * 1.5, rng.normal(size=(n, m))
    Q, R = np.eye(n), 2.0 * np.eye(m)
    K, S = dlqr(A, B, Q, R)
    x_star, u_star = rng.normal(size=n), rng.normal(size=m)
    inputs = StepInputs(tuple(f"p{i}" for i in range(m)), bounds or ((-np.inf, np.inf),) * m)
    law = PredictiveFeedback(inputs, x_star, u_star, K, step=lambda x, u: x_star + A @ (x - x_star) + B @ (u - u_star),
                             B=B, S=S, R=R, tol=1e-13)  # fmt: skip
    return law, A, B, S, R, rng


def test_the_predictive_law_on_a_linear_map_is_lqr():
    """argmin (x+)^T S (x+) + u^T R u with x+ = A x + B u is LQR's -K x (S from the Riccati
    equation): the law returns it, in one simulated step past the LQR guess."""
    law, *_, rng = _linear_law()
    for _ in range(5):
        x = law.x + rng.normal(size=len(law.x))
        law(0, x)
        np.testing.assert_allclose(law.history[-1], law.u - law.K @ (x - law.x), rtol=0, atol=1e-12)
    assert law.predicted == 5 * 1  # the LQR guess is already the minimizer


def test_the_predictive_law_minimizes_the_cost_within_the_bounds():
    """With a bound that binds, the law's input is the bounded minimizer of the one-step cost
    (against L-BFGS-B on the cost itself)."""
    law, A, B, S, R, rng = _linear_law()
    x = law.x + 3.0 * rng.normal(size=len(law.x))
    free = law.u - law.K @ (x - law.x)
    low = law.u[0] - 0.5 * abs(free[0] - law.u[0])
    high = law.u[0] + 0.5 * abs(free[0] - law.u[0])
    law.inputs = StepInputs(law.inputs.names, ((low, high), (-np.inf, np.inf)))
    law(0, x)
    got = law.history[-1]

    def cost(u):
        e = A @ (x - law.x) + B @ (u - law.u)
        return e @ S @ e + (u - law.u) @ R @ (u - law.u)

    best = scipy.optimize.minimize(cost, law.inputs.clip(free), method="L-BFGS-B",
                                   bounds=[(low, high), (None, None)], options={"ftol": 1e-15, "gtol": 1e-12})  # fmt: skip
    assert got[0] in (low, high)  # the bound binds
    np.testing.assert_allclose(got, best.x, rtol=0, atol=1e-6)
    assert cost(got) <= best.fun + 1e-9


def test_the_updates_within_the_step_on_a_linear_map_return_lqr():
    """On a linear step map whose states at touchdown and at the bottom are linear in the apex
    state and the inputs set before them (and reach every direction of the apex), re-solving the
    later inputs at each event from the state there gives LQR's own input, to round-off."""
    rng = np.random.default_rng(5)
    n, ny = 4, 6
    names = ("a", "b@touchdown", "c@bottom")
    A, B = rng.normal(size=(n, n)) * 1.5, rng.normal(size=(n, 3))
    x_star, u_star = rng.normal(size=n), rng.normal(size=3)
    states = []
    for timing, before in (("@touchdown", 1), ("@bottom", 2)):
        Y, Yu = rng.normal(size=(ny, n)), rng.normal(size=(ny, 3))
        Yu[:, before:] = 0.0  # an input set at or after the event does not change the state there
        states.append(EventState(timing, rng.normal(size=ny), Y, Yu))
    inputs = StepInputs(names, ((-np.inf, np.inf),) * 3)
    lin = StepLinearization(ControlledCycle(x_star, u_star, 0.0, 0), inputs, A, B, tuple(states))
    d = design(lin, "lqr-within", R=2.0 * np.eye(3))
    assert [(u.timing, u.rest) for u in d.updates] == [("@touchdown", (1, 2)), ("@bottom", (2,))]
    for _ in range(5):
        dx = rng.normal(size=n)
        law = WithinStepFeedback(inputs, x_star, u_star, d.K, updates=d.updates, keep=list(range(ny)))
        law(0, x_star + dx)
        lqr = law.history[-1].copy()
        for ev, hook in zip(states, (law.at_touchdown, law.at_bottom)):
            hook(0, ev.y + ev.Y @ dx + ev.Yu @ (law.history[-1] - u_star))
        np.testing.assert_allclose(law.history[-1], lqr, rtol=0, atol=1e-12)
        np.testing.assert_allclose(lqr, u_star - d.K @ dx, rtol=0, atol=1e-12)


TOUCHDOWN_INPUTS = ("hip.rest", "leg.rest", "hip.rest@touchdown")
"""The inputs without the leg rest at the bottom: the only energy input the hip rest at touchdown."""
SLOW = 1000 * np.eye(3)
"""The input weight the predictive law needs with those inputs (scripts/stabilize_weights.py's sweep)."""


def _linearized(model: str, names) -> tuple:
    hopper = hp.load(model)
    gait = hp.find_gait(hopper, 5.0, analysis="fixed_point")
    return hopper, linearized(hopper, gait.x, names)


@pytest.fixture(scope="module")
def utcs():
    return _linearized("utcs", DEFAULT_INPUTS)


def test_mpc_keeps_utcs_hopping_where_lqr_falls():
    """UTCS (multipliers 31 and -9.4) over 1 cm of ground noise, with the hip rest at touchdown
    the only energy input: LQR falls within a few hops, the predictive law with the same cost
    (``r = 1000``, which these inputs need) keeps it hopping, its inputs within the bounds."""
    hopper, lin = _linearized("utcs", TOUCHDOWN_INPUTS)
    ground = ground_profile(100, 0.01, seed=0)
    lqr = run_closed_loop(hopper, lin, design(lin, "lqr", R=SLOW).K, ground, conditions=PAPER)
    assert lqr.fall is not None and lqr.survived < 20
    mpc = design(lin, "mpc", R=SLOW)
    np.testing.assert_allclose(mpc.K, design(lin, "lqr", R=SLOW).K)  # its linearization
    run = run_closed_loop(hopper, lin, mpc.law, ground, conditions=PAPER)
    assert run.fall is None and run.survived == 100
    assert run.injected_per_hop > 0


def test_a_leg_rest_set_at_the_bottom_keeps_utls_hopping():
    """UTLS (multipliers up to 66) over 1 cm of ground noise under the predictive law: with the
    hip rest at touchdown the only energy input it falls within a few tens of hops; with the
    default inputs, the leg's rest length set at the bottom of the stance as well, it keeps
    hopping."""
    ground = ground_profile(100, 0.01, seed=0)
    runs = []
    for names, R in ((TOUCHDOWN_INPUTS, SLOW), (DEFAULT_INPUTS, None)):
        hopper, lin = _linearized("utls", names)
        runs.append(run_closed_loop(hopper, lin, design(lin, "mpc", R=R).law, ground, conditions=PAPER))
    assert runs[0].fall is not None and runs[0].survived < 50
    assert runs[1].fall is None and runs[1].survived == 100


def test_mpc_recovers_utcs_from_a_five_centimetre_step_down(utcs):
    """The control issue's step: 5 cm down (10 % of the leg) at the 10th touchdown. With the
    default inputs UTCS is back within ``recovers``' 1e-2 of the cycle after 150 hops (its
    slowest closed-loop multiplier is 0.10); with the hip rest at touchdown the only energy input
    (and the weight it needs: slowest multiplier 0.995) it is still more than 1e-2 off."""
    hopper, lin = utcs
    ground = ground_profile(150, step_down=0.05)
    assert np.abs(design(lin, "mpc").multipliers).max() < 0.5
    assert recovers(hopper, lin, design(lin, "mpc").law, ground, conditions=PAPER)
    _, slow = _linearized("utcs", TOUCHDOWN_INPUTS)
    assert np.abs(design(slow, "mpc", R=SLOW).multipliers).max() > 0.99
    run = run_closed_loop(hopper, slow, design(slow, "mpc", R=SLOW).law, ground, conditions=PAPER)
    assert run.fall is None and np.abs(run.apexes[-1] - slow.cycle.x).max() > 1e-2


def test_within_step_updates_keep_utcs_hopping_where_lqr_falls(utcs):
    """UTCS (multipliers 31 and -9.4) over 1 cm of ground noise with the default inputs: LQR's
    gain alone lets it fall within tens of hops; the same gain with the inputs within the step
    solved for again at touchdown and at the bottom keeps it hopping (within the bounds), and
    pays for the losses."""
    hopper, lin = utcs
    ground = ground_profile(100, 0.01, seed=0)
    lqr = run_closed_loop(hopper, lin, design(lin, "lqr").law, ground, conditions=PAPER)
    assert lqr.fall is not None and lqr.survived < 50
    law = design(lin, "lqr-within").law
    run = run_closed_loop(hopper, lin, law, ground, conditions=PAPER)
    assert run.fall is None and run.survived == 100
    assert run.injected_per_hop > 0
    np.testing.assert_array_equal(law.K, design(lin, "lqr").K)


def test_lqr_recovers_the_basin_the_passive_gait_leaves(chls):
    """A 3 x 3 grid of apex height (+-2 cm) and speed (+-0.2 m/s) perturbations: LQR brings CHLS
    back from each within 60 hops, the same on a process pool; the passive gait from none."""
    hopper, gait, inputs, lin = chls
    K = design(lin, "lqr").K
    serial = basin(hopper, lin, K, points=3, hops=60, conditions=PAPER)
    with ProcessPoolExecutor(2) as pool:
        assert basin(hopper, lin, K, points=3, hops=60, executor=pool, conditions=PAPER) == serial == 1.0
    assert basin(hopper, *passive_loop(hopper, gait.x, inputs), points=3, hops=60, conditions=PAPER) == 0.0


def test_deadbeat_places_every_multiplier_near_zero(chls):
    _, _, _, lin = chls
    assert design(lin, "deadbeat").spectral_radius < 1e-3


def test_stabilize_command(tmp_path):
    r = run_cli("stabilize", "--model", "chls", "--hops", "20", "--ground-noise", "0.005", "--json",
                str(tmp_path / "s.json"))  # fmt: skip
    assert r.returncode == 0, r.stderr
    assert "20 of 20 hops" in r.stdout and "controllable" in r.stdout
    r = run_cli("stabilize", "--model", "chls", "--controller", "lqr-within", "--hops", "20", "--ground-noise",
                "0.005", "--json", str(tmp_path / "w.json"))  # fmt: skip
    assert r.returncode == 0, r.stderr
    assert "basin fraction" not in r.stdout
    updates = json.loads((tmp_path / "w.json").read_text())["updates"]
    assert [(u["at"], u["inputs"]) for u in updates] == [
        ("@touchdown", ["hip.rest@touchdown", "leg.rest@bottom"]),
        ("@bottom", ["leg.rest@bottom"]),
    ]
    r = run_cli("stabilize", "--model", "chls", "--hops", "5", "--robustness", "--workers", "2")
    assert r.returncode == 0, r.stderr
    assert "basin fraction 1.00" in r.stdout, r.stdout
    for args, needle in ((("--inputs", "hip.rset"), "--inputs hip.rset"), (("--hops", "0"), "--hops"),
                         (("--bound", "hip.rest=1:0"), "--bound"), (("--workers", "2"), "--robustness"),
                         (("--robustness", "--scheduler", "10.0.0.1:8786"), "--scheduler"),
                         (("--seed", "-1"), "--seed")):  # fmt: skip
        bad = run_cli("stabilize", "--model", "chls", *args)
        assert bad.returncode == 2 and needle in bad.stderr and bad.stderr.count("\n") == 1, bad.stderr


def test_under_unilateral_contact_no_hop_pulls_and_every_joule_is_counted(chls):
    """CHLS under LQR within the step over 1 cm of ground noise, the honest defaults (unilateral
    contact, the apex measured from the last touchdown's ground): no hop survived started its
    stance with the ground pulling (nor anywhere in it: the least force of each recorded stance,
    on the dense output, is >= 0), and the run ends in ``ground_pulls`` exactly where such a hop
    comes. Each hop's energy balance closes to 1e-8 J with every input's work (at apex, at
    touchdown, at the bottom) and the impact's and liftoff's changes; the channels' work adds up
    to the net injected; gross >= net."""
    hopper, _, _, lin = chls
    run = run_closed_loop(hopper, lin, design(lin, "lqr-within").law, ground_profile(300, 0.01, seed=0))
    assert run.conditions == LoopConditions() and run.survived > 0
    assert run.pulling_hops == 0 and run.start_grf_z.min() >= 0
    assert run.fall is None or run.fall.startswith("ground_pulls")
    assert np.abs(run.energy_residual).max() < 1e-8
    per_hop = sum(a.work for a in run.accounts)
    assert np.mean(per_hop) == pytest.approx(run.injected_per_hop, abs=1e-12)
    assert run.gross_per_hop >= abs(run.injected_per_hop) and run.absorbed_per_hop <= 0
    assert any(a.name == "hip.rest" and a.negative_work < 0 for a in run.accounts)  # the apex's work counts
    recorded = run_closed_loop(hopper, lin, design(lin, "lqr-within").law, ground_profile(60, 0.01, seed=0),
                               record=True)  # fmt: skip
    lows = [sim.steps[0].min_grf_z for sim, _, _ in recorded.recorded if sim.steps]
    assert len(lows) == min(recorded.survived, 60) > 0 and min(lows) >= 0  # over the whole stances, dense
    bilateral = run_closed_loop(hopper, lin, design(lin, "lqr-within").law, ground_profile(300, 0.01, seed=0),
                                conditions=LoopConditions("bilateral"))  # fmt: skip
    assert bilateral.survived >= run.survived
    np.testing.assert_allclose(bilateral.apexes[: run.survived + 1], run.apexes, atol=1e-12)
    if (
        run.fall is not None
    ):  # the hop it fell at, the first whose stance would start pulling, and by how much
        force = float(run.fall.split("f_z ")[1].split(" N")[0])
        assert f"at hop {run.survived + 1}:" in run.fall and force < -1e-6


def test_the_energy_carries_from_hop_to_hop(chls):
    """On a level ground from 1 cm above the cycle, each hop starts with the energy the hop
    before ended with (the inputs it left in force carried over, their return at the apex
    counted as work), so the hops' balances chain into the run's: the energy at the last apex
    minus the first is every input's work plus every impact's and liftoff's change, to 1e-8 J."""
    hopper, _, _, lin = chls
    start = lin.cycle.x.copy()
    start[hopper.layout.index("z")] += 0.01
    run = run_closed_loop(hopper, lin, design(lin, "lqr-within").law, np.zeros(30), start=start, record=True)
    steps = [sim.steps[0] for sim, _, _ in run.recorded]
    assert len(steps) == 30
    for before, after in zip(steps, steps[1:]):
        assert after.start_energy == pytest.approx(before.apex.energy_after, abs=1e-9)
    total = steps[-1].apex.energy_after - steps[0].start_energy
    counted = sum(s.injected + s.impact_loss + s.liftoff_loss for s in steps)
    assert abs(total - counted) < 1e-8


def test_the_controller_sees_the_ground_only_once_it_has_touched_it(chls):
    """A 5 cm step down at the 10th touchdown: with and without preview the runs are the same
    up to the apex before it (the ground level), and differ from there (the previewing controller
    acts on the step before the foot meets it)."""
    hopper, _, _, lin = chls
    ground = ground_profile(14, step_down=0.05)
    law = design(lin, "lqr").law
    seen = run_closed_loop(hopper, lin, law, ground, conditions=PAPER)
    blind = run_closed_loop(hopper, lin, law, ground, conditions=LoopConditions("bilateral"))
    np.testing.assert_array_equal(seen.apexes[:11], blind.apexes[:11])
    assert np.abs(seen.apexes[11] - blind.apexes[11]).max() > 1e-4
