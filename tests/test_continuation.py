"""Continuation: maps with known answers (a fold, the logistic map's period doubling, a
Neimark-Sacker point), and a hopper branch whose points agree with Newton alone."""

import numpy as np
import pytest

import hopper_pin as hp
from hopper_pin.continuation import GaitBranch, continue_branch


class _Map:
    """A map ``P(z; lam)`` given in closed form: ``F = P(z) - z`` and ``DP``."""

    def __init__(self, P, DP, DPdlam):
        self.P, self.DP, self.DPdlam = P, DP, DPdlam
        self.size = len(P(np.zeros(2), 0.0)) if callable(P) else 1

    def residual(self, u):
        return self.P(u[:-1], u[-1]) - u[:-1]

    def jacobian(self, u):
        n = len(u) - 1
        return np.hstack((self.DP(u[:-1], u[-1]) - np.eye(n), self.DPdlam(u[:-1], u[-1]).reshape(n, 1)))

    def multipliers(self, u):
        return np.linalg.eigvals(self.DP(u[:-1], u[-1]))


def test_fold_is_found_at_its_parameter():
    # P(z) = z + lam - z^2: fixed points z = +-sqrt(lam), a fold at lam = 0
    fold = _Map(
        lambda z, lam: z + lam - z**2, lambda z, lam: np.array([[1 - 2 * z[0]]]), lambda z, lam: np.ones(1)
    )
    branch = continue_branch(fold, np.array([1.0, 1.0]), direction=-1, ds=0.1, max_points=40)
    lp = [p for p in branch.points if p.label == "LP"]
    assert len(lp) == 1 and abs(lp[0].parameter) < 1e-8
    # distance of each point to the curve lam = z^2 (the z error at fixed lam is ill-conditioned
    # at the fold, where dz/dlam is infinite)
    assert max(abs(p.parameter - p.u[0] ** 2) / np.hypot(2 * p.u[0], 1.0) for p in branch.points) < 1e-9
    assert branch.points[-1].u[0] < 0  # round the fold onto the other half
    assert "located to about" not in branch.message  # located to 1e-8: nothing to qualify


def test_logistic_period_doubling_at_three():
    logistic = _Map(
        lambda z, r: r * z * (1 - z), lambda z, r: np.array([[r * (1 - 2 * z[0])]]), lambda z, r: z * (1 - z)
    )
    r0 = 2.5
    branch = continue_branch(logistic, np.array([1 - 1 / r0, r0]), ds=0.05, max_points=30, bounds=(0, 3.5))
    pd = [p for p in branch.points if p.label == "PD"]
    assert len(pd) == 1 and abs(pd[0].parameter - 3.0) < 1e-8 * 3
    assert pd[0].multipliers[0] == pytest.approx(-1.0, abs=1e-7)
    assert branch.points[-1].unstable == 1


def test_neimark_sacker_point():
    theta = 0.7

    def P(z, lam):
        c, s = np.cos(theta), np.sin(theta)
        return lam * np.array([c * z[0] - s * z[1], s * z[0] + c * z[1]]) + z**3

    def DP(z, lam):
        c, s = np.cos(theta), np.sin(theta)
        return lam * np.array([[c, -s], [s, c]]) + np.diag(3 * z**2)

    def dlam(z, lam):
        c, s = np.cos(theta), np.sin(theta)
        return np.array([c * z[0] - s * z[1], s * z[0] + c * z[1]])

    ns_map = _Map(P, DP, dlam)
    branch = continue_branch(ns_map, np.array([0.0, 0.0, 0.8]), ds=0.05, max_points=20, bounds=(0, 1.3))
    ns = [p for p in branch.points if p.label == "NS"]
    assert len(ns) == 1 and abs(ns[0].parameter - 1.0) < 1e-8
    assert np.abs(np.abs(ns[0].multipliers) - 1).max() < 1e-7


def test_hopper_branch_points_are_fixed_points_newton_agrees():
    hopper = hp.load("utcs")
    gait = hp.find_gait(hopper, 5.0, analysis="fixed_point")
    problem = GaitBranch(hopper, "speed")
    branch = continue_branch(problem, problem.start(gait.x), ds=0.1, ds_max=0.25, max_points=4)
    assert len(branch.points) == 4
    for p in branch.points:
        assert p.residual < 1e-10
    last = branch.points[-1]
    assert last.parameter > 5.2
    again = hp.find_gait(hopper, last.parameter, guess=problem.apex(last.u) + 1e-4, analysis="fixed_point")
    np.testing.assert_allclose(again.x, problem.apex(last.u), atol=1e-8)


def test_hopper_continue_writes_the_branch(tmp_path):
    import csv
    import json

    from conftest import run_cli

    out = run_cli("continue", "--model", "chls", "--param", "hip.stiffness", "--max-points", "3", "--ds", "0.2",
                  "--out", str(tmp_path / "b"), "--quiet")  # fmt: skip
    assert out.returncode == 0, out.stderr
    rows = list(csv.DictReader((tmp_path / "b" / "branch.csv").open()))
    assert len(rows) == 5 and rows[0]["label"] == "EP" and rows[-1]["label"] == "EP"
    values = [float(r["value"]) for r in rows]
    assert values == sorted(values) and min(values) < 10.0 < max(values)
    assert all(float(r["residual"]) < 1e-10 for r in rows)
    import pyarrow.parquet as pq

    table = pq.read_table(tmp_path / "b" / "branch.parquet").to_pylist()
    assert [t["value"] for t in table] == values and [t["label"] for t in table] == [r["label"] for r in rows]
    data = json.loads((tmp_path / "b" / "branch.json").read_text())
    assert data["kind"] == "branch" and len(data["points"]) == 5
    for f in ("branch.png", "branch.pdf", "multipliers.png", "multipliers.pdf"):
        assert (tmp_path / "b" / f).stat().st_size > 5000, f
    bad = run_cli("continue", "--model", "chls", "--param", "hip.law")
    assert bad.returncode == 2 and "--param hip.law: expected a numeric parameter" in bad.stderr


def test_a_monitored_event_is_located():
    """A problem's monitors (a hopper's minimum ground force) are located like the other labels."""

    class Monitored(_Map):
        def monitors(self, u):
            return {"NG": u[-1] - 0.5, "GR": 1.0}

    fold = Monitored(
        lambda z, lam: z + lam - z**2, lambda z, lam: np.array([[1 - 2 * z[0]]]), lambda z, lam: np.ones(1)
    )
    branch = continue_branch(fold, np.array([1.0, 1.0]), direction=-1, ds=0.1, max_points=10)
    ng = [p for p in branch.points if p.label == "NG"]
    assert len(ng) == 1 and abs(ng[0].parameter - 0.5) < 1e-8


def test_a_restart_from_a_label_continues_the_same_branch(tmp_path):
    from conftest import run_cli

    first = run_cli("continue", "--model", "chls", "--param", "hip.stiffness", "--direction", "up",
                    "--max-points", "3", "--ds", "0.2", "--out", str(tmp_path / "a"), "--quiet")  # fmt: skip
    assert first.returncode == 0, first.stderr
    restarts = sorted((tmp_path / "a").glob("restart_*_EP.json"))
    assert len(restarts) == 1
    again = run_cli("continue", "--restart", str(restarts[0]), "--direction", "up", "--max-points", "2",
                    "--ds", "0.2", "--out", str(tmp_path / "b"), "--quiet")  # fmt: skip
    assert again.returncode == 0, again.stderr
    import csv

    a = list(csv.DictReader((tmp_path / "a" / "branch.csv").open()))
    b = list(csv.DictReader((tmp_path / "b" / "branch.csv").open()))
    assert float(b[0]["value"]) == pytest.approx(float(a[-1]["value"]), abs=1e-12)
    assert float(b[0]["z"]) == pytest.approx(float(a[-1]["z"]), abs=1e-12)
    assert float(b[1]["value"]) > float(b[0]["value"])
    wrong = run_cli("continue", "--restart", str(restarts[0]), "--param", "speed")
    assert wrong.returncode == 2 and "continues hip.stiffness" in wrong.stderr


def test_branch_switching_at_a_transcritical_branch_point():
    from hopper_pin.continuation import crossing_tangent, switch_branch

    # P(z) = z + z (lam - z) / 2: the branches z = 0 and z = lam cross at (0, 0)
    trans = _Map(
        lambda z, lam: z + z * (lam - z) / 2,
        lambda z, lam: np.array([[1 + (lam - 2 * z[0]) / 2]]),
        lambda z, lam: z / 2,
    )
    branch = continue_branch(trans, np.array([0.0, -1.0]), ds=0.1, max_points=30, bounds=(-1, 1))
    (bp,) = [p for p in branch.points if p.label == "BP"]
    assert abs(bp.parameter) < 1e-8 and abs(bp.u[0]) < 1e-12
    other = switch_branch(trans, bp, crossing_tangent(bp), ds=0.1, max_points=10, bounds=(-1, 1))
    assert len(other.points) > 10
    assert all(abs(p.u[0] - p.parameter) < 1e-9 for p in other.points)  # on z = lam
    assert min(p.parameter for p in other.points) < -0.5 < 0.5 < max(p.parameter for p in other.points)


class _FailingNear(_Map):
    """A map whose evaluation fails within ``radius`` of ``lam0`` (as a body's corrector does at a
    branch point, where the augmented Jacobian is singular)."""

    def __init__(self, P, DP, DPdlam, lam0, radius):
        super().__init__(P, DP, DPdlam)
        self.lam0, self.radius = lam0, radius

    def residual(self, u):
        return None if abs(u[-1] - self.lam0) < self.radius else super().residual(u)


def test_a_branch_point_the_corrector_cannot_reach_is_labelled_with_how_far_off_it_may_be():
    # the transcritical crossing of z = 0 and z = lam at (0, 0), the map failing within 1e-4 of it
    trans = _FailingNear(
        lambda z, lam: z + z * (lam - z) / 2,
        lambda z, lam: np.array([[1 + (lam - 2 * z[0]) / 2]]),
        lambda z, lam: z / 2,
        0.0,
        1e-4,
    )
    branch = continue_branch(trans, np.array([0.0, -1.0]), ds=0.1, max_points=30, bounds=(-1, 1))
    (bp,) = [p for p in branch.points if p.label == "BP"]
    assert 1e-4 <= abs(bp.parameter) < 1e-3
    said = branch.message.split("BP at ")[1]
    within = float(said.split("to about +-")[1].split(" ")[0])
    assert abs(bp.parameter) <= 1.5 * within and within < 1e-2  # the true point lies that far, as said
    assert branch.points[-1].parameter > 0.5  # the branch goes on past it


def test_branch_switching_at_period_doubling_onto_the_period_two_branch():
    from hopper_pin.continuation import doubling_tangent, switch_branch

    def f(z, r):
        return r * z * (1 - z)

    def df(z, r):
        return r * (1 - 2 * z)

    logistic = _Map(lambda z, r: f(z, r), lambda z, r: np.array([[df(z[0], r)]]), lambda z, r: z * (1 - z))
    twice = _Map(
        lambda z, r: f(f(z, r), r),
        lambda z, r: np.array([[df(f(z[0], r), r) * df(z[0], r)]]),
        lambda z, r: f(z, r) * (1 - f(z, r)) + df(f(z, r), r) * z * (1 - z),
    )
    branch = continue_branch(logistic, np.array([0.6, 2.5]), ds=0.05, max_points=30, bounds=(0, 3.5))
    (pd,) = [p for p in branch.points if p.label == "PD"]
    pd2 = continue_branch(twice, pd.u, max_points=1).points[0]  # the same point on the doubled map
    two = switch_branch(twice, pd2, doubling_tangent(pd), ds=0.02, both=False, max_points=60, bounds=(0, 3.5))
    assert two.points[-1].parameter > 3.45
    # the period-2 orbit doubles again (period 4) at r = 1 + sqrt(6)
    (pd4,) = [p for p in two.points if p.label == "PD"]
    assert abs(pd4.parameter - (1 + np.sqrt(6))) < 1e-8 * 3.45
    for p in two.points[1:]:
        r, z = p.parameter, p.u[0]
        roots = (r + 1 + np.array([-1, 1]) * np.sqrt((r - 3) * (r + 1))) / (2 * r)
        assert np.min(np.abs(roots - z)) < 1e-9  # a period-2 point of the logistic map
        assert abs(f(z, r) - z) > 1e-3  # and not a fixed point


def test_switch_needs_a_branch_point_restart(tmp_path):
    from conftest import run_cli

    r = run_cli("continue", "--model", "chls", "--param", "speed", "--switch", "--out", str(tmp_path))
    assert r.returncode == 2 and "--switch: needs --restart" in r.stderr


def test_period_doubling_is_withheld_where_the_multipliers_are_not_accurate():
    """The energy multiplier's distance from 1 bounds the multipliers' error; a PD crossing
    closer to -1 than that is not labelled, and the branch's message says so."""

    class Logistic(_Map):
        error = 0.0

        def energy_multiplier(self, u):
            return 1.0 + self.error

    logistic = Logistic(
        lambda z, r: r * z * (1 - z), lambda z, r: np.array([[r * (1 - 2 * z[0])]]), lambda z, r: z * (1 - z)
    )
    options = {"ds": 0.05, "max_points": 30, "bounds": (0, 3.5)}
    accurate = continue_branch(logistic, np.array([0.6, 2.5]), **options)
    assert [p.label for p in accurate.points].count("PD") == 1
    logistic.error = 0.5  # the multipliers are known to 0.5 only
    vague = continue_branch(logistic, np.array([0.6, 2.5]), **options)
    assert "PD" not in [p.label for p in vague.points] and "PD between" in vague.message
    assert "withheld" in vague.message


@pytest.fixture(scope="module")
def chls_period_doubling():
    """The PD point of the CHLS speed branch (near 2.31 m/s), located from a cycle at 2.4 m/s."""
    hopper = hp.load("chls")
    start = hp.find_gait(hopper, 2.4).best
    problem = GaitBranch(hopper, "speed")
    branch = continue_branch(problem, problem.start(start.apex), direction=-1, ds=0.05, max_points=6)
    (pd,) = [p for p in branch.points if p.label == "PD"]
    return hopper, problem, pd


def test_the_step_on_the_energy_level_has_the_gaits_multipliers_where_energy_is_conserved():
    """``level_jacobian`` (xdot moved to keep the energy) has the multipliers of ``DP`` without
    the energy one when the cycle loses no energy (the energy-neutral cycle EN), and differs by
    about the loss elsewhere."""
    hopper = hp.load("chls")
    problem = GaitBranch(hopper, "speed")
    start = problem.start(hp.find_gait(hopper, 5.0).best.apex)
    branch = continue_branch(problem, start, ds=0.05, max_points=8)
    (en,) = [p for p in branch.points if p.label == "EN"]

    def gap(u):
        level = np.linalg.eigvals(problem.level_jacobian(u))
        mu = problem.multipliers(u)
        return np.abs(np.sort_complex(level) - np.sort_complex(mu)).max(), abs(problem.cycle(u).energy_change)

    gap_en, loss_en = gap(en.u)
    gap_5, loss_5 = gap(start)
    assert loss_en < 1e-6 and gap_en < 1e-7
    assert loss_5 > 100 * loss_en and gap_5 > 100 * gap_en


def test_doubled_gait_jacobian_against_central_differences(chls_period_doubling):
    """The chain rule through two steps and the energy restored between them, in speed and in a
    registry parameter, against central differences of the residual (a V over the step size
    with its minimum below 1e-7 relative)."""
    from hopper_pin.continuation import DoubledGaitBranch
    from hopper_pin.maps.poincare import central_jacobian

    hopper, _, pd = chls_period_doubling
    off = 1e-2 * np.array([0.01, 0.02, 0.3, 0.1, -0.2, 0.05])
    for parameter in ("speed", "hip.stiffness"):
        u = pd.u if parameter == "speed" else np.append(pd.u[:-1], hopper.value(parameter))
        doubled = DoubledGaitBranch(hopper, parameter, pd.parameter, rtol=1e-12, atol=1e-12)
        J = doubled.jacobian(u + off)
        errors = []
        for h in (1e-3, 1e-4, 1e-5, 1e-6):
            fd, _ = central_jacobian(doubled.residual, u + off, h)
            errors.append(np.abs(J - fd).max() / np.abs(J).max())
        assert min(errors) < 1e-7 and errors[0] > 10 * min(errors), (parameter, errors)


def test_a_hopper_switches_at_period_doubling_onto_its_period_two_branch(chls_period_doubling):
    from hopper_pin.continuation import switch_gait_branch
    from hopper_pin.gaits.analysis import apex_energy

    hopper, problem, pd = chls_period_doubling
    doubled, two = switch_gait_branch(hopper, "speed", 5.0, pd.u, "PD", ds=0.05, max_points=12)
    assert doubled.steps == 2 and len(two.points) == 13
    # at the PD point the two steps' multipliers are the squares of one step's
    single = np.sort(np.abs(np.linalg.eigvals(problem.level_jacobian(pd.u))))
    assert np.allclose(np.sort(np.abs(two.points[0].multipliers)), single**2, rtol=1e-8, atol=1e-10)
    for p in two.points[1:]:
        assert p.residual < 1e-10
        x0, x1, _, _ = doubled._two(p.u)
        assert np.abs(x1 - x0).max() > 1e-2  # the middle apex is another state: period 2
        # two steps simulated without the restoration lose more than the first step's loss
        dyn = doubled.map.dynamics({})
        assert -doubled.cycle(p.u).energy_change > apex_energy(dyn, x0) - apex_energy(dyn, x1) > 0
    for p in two.points[1:4]:
        x0, x1, _, _ = doubled._two(p.u)
        # near the PD the whole state comes back after two steps up to the losses (the passive
        # criterion on the speed, as for the period-1 cycles)
        assert abs(doubled.cycle(p.u).speed_mismatch) < 1e-3
        # the orbit's two apexes have speeds on either side of the PD's: a branch in the
        # section's speed crosses the period-1 branch at an angle, each orbit once on this half
        assert x0[doubled.k] < pd.parameter < x1[doubled.k]
    # the period-2 orbit doubles again (period 4): a multiplier of its two steps through -1
    (pd4,) = [p for p in two.points if p.label == "PD"]
    assert np.min(np.abs(pd4.multipliers + 1.0)) < 1e-6
    assert 2.0 < pd4.parameter < pd.parameter


def test_continue_switches_from_a_pd_restart_file_onto_the_period_two_branch(tmp_path):
    import json

    from conftest import run_cli

    one, two = tmp_path / "one", tmp_path / "two"
    r = run_cli("continue", "--model", "chls", "--param", "speed", "--speed", "2.4", "--direction", "down",
                "--max-points", "5", "--out", str(one), "--quiet")  # fmt: skip
    assert r.returncode == 0, r.stderr
    (restart,) = one.glob("restart_*_PD.json")
    r = run_cli(
        "continue", "--restart", str(restart), "--switch", "--max-points", "2", "--out", str(two), "--quiet"
    )
    assert r.returncode == 0, r.stderr
    assert "3 points of a period-2 branch" in r.stdout
    rows = json.loads((two / "branch.json").read_text())["points"]
    assert [row["steps"] for row in rows] == [2, 2, 2]
    assert all(row["residual"] < 1e-10 and row["passive"] for row in rows)
    again = run_cli(
        "continue", "--restart", str(next(two.glob("restart_*.json"))), "--switch", "--out", str(tmp_path)
    )
    assert again.returncode == 2 and "of a period-2 branch" in again.stderr
