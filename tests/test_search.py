"""Newton search on the apex map, the monodromy matrix, and hopper-find-gait."""

import json
from pathlib import Path

import numpy as np
import pytest
from conftest import run_cli

import hopper_pin as hp
from hopper_pin.dynamics.terms import PinocchioDynamics
from hopper_pin.gaits.solver import GaitProblem, newton
from hopper_pin.maps.poincare import monodromy, return_map
from hopper_pin.model.paper_tables import CHLS_LEADING_EIGENVALUES_TEXT, TABLE_II
from hopper_pin.settings import Tolerances

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="module")
def gaits():
    """CHLS and UTCS cycles found from their stored guesses (no scan)."""
    return {name: hp.find_gait(hp.load(name), 5.0) for name in ("chls", "utcs")}


@pytest.mark.parametrize("name", ["chls", "utcs"])
def test_fixed_point_is_a_fixed_point(gaits, name):
    result = gaits[name]
    assert result.success, result.message
    fp = result.best
    # re-evaluate independently: a fresh load, fresh Pinocchio data, the plain return map
    fresh = PinocchioDynamics(hp.load(name))
    nxt = return_map(fresh, fp.apex).apex
    free = [i for i, n in enumerate(fresh.layout.section_names) if n != "xdot"]
    assert np.abs(nxt[free] - fp.apex[free]).max() < 1e-9
    k = fp.eigen.energy_index
    assert abs(fp.eigen.values[k] - 1.0) < 1e-3
    assert fp.eigen.energy_alignment > 0.999
    # the split adds up to the apex-to-apex change within the phases' integration error (1e-7 relative)
    total = hp.dynamics.terms.energy(fresh, fp.full_state[:5], fp.full_state[5:]).total
    assert fp.measures.energy_change == pytest.approx(
        fp.measures.impact_loss + fp.measures.liftoff_loss, abs=1e-7 * total
    )


@pytest.mark.parametrize("name", ["chls", "utcs"])
def test_newton_converges_quadratically(gaits, name):
    r = np.array(gaits[name].best.newton.residuals)
    assert r[-1] < 1e-10
    # every step from below 1e-2 down to the noise floor squares the residual (up to a constant)
    pairs = [(a, b) for a, b in zip(r[:-1], r[1:]) if a < 1e-2 and a > 1e-9]
    assert pairs, r
    for a, b in pairs:
        assert b < 50.0 * a * a, r


def test_monodromy_is_consistent(gaits):
    fp = gaits["chls"].best
    dyn = PinocchioDynamics(hp.load("chls"))
    d6, d5 = (monodromy(dyn, fp.apex, eps, method="fd").matrix for eps in (1e-6, 1e-5))
    assert np.abs(d6 - d5).max() < 1e-5 * np.abs(d6).max()
    delta = 1e-5 * np.array([1.0, -0.5, 0.3, 0.2, -0.7, 0.4])
    linear = d6 @ delta
    actual = return_map(dyn, fp.apex + delta).apex - return_map(dyn, fp.apex).apex
    assert np.abs(actual - linear).max() < 1e-3 * np.abs(linear).max()


@pytest.fixture(scope="module")
def free_stiffness(gaits):
    """CHLS with a free hip stiffness at two tight tolerances."""
    start = gaits["chls"].best.apex
    return {
        rtol: hp.find_gait(
            hp.load("chls"), 5.0, guess=start, free=("hip.stiffness",), tolerances=Tolerances(rtol, rtol / 10)
        )
        for rtol in (1e-10, 1e-12)
    }


def test_free_hip_stiffness_gives_an_energy_conserving_cycle(gaits, free_stiffness):
    """Both losses are squares, so the energy-neutral cycle is a tangency in K_h (docs/explanation/return_map.md, "Free
    parameters"): the search finds the vertex, which is well-posed."""
    result = free_stiffness[1e-12]
    assert result.success, result.message
    fp = result.best
    # at the bundled 10 Nm/rad the cycle loses energy; at the stiffness found it loses none
    assert abs(gaits["chls"].best.measures.energy_change) > 1e-4
    assert abs(fp.measures.energy_change) < 1e-9
    assert abs(fp.measures.impact_loss) < 1e-9 and abs(fp.measures.liftoff_loss) < 1e-9
    assert fp.residual_check < 1e-10
    assert (
        round(fp.parameters["hip.stiffness"], 4) == 8.8456
    )  # docs/explanation/return_map.md, "Free parameters"
    assert "tangency" in fp.newton.message


def test_free_hip_stiffness_is_reproducible_across_tolerances(free_stiffness):
    k = [r.best.parameters["hip.stiffness"] for r in free_stiffness.values()]
    assert abs(k[0] - k[1]) < 1e-6 * k[1], k
    # the reproducibility a result states is measured: at rtol 1e-10 its own solve at 1e-12 moves
    # it about as far as the search run at 1e-12 does (the same order: the energy-neutral K_h is a
    # tangency's vertex, found from different starts to about its precision), and the table says so
    coarse = free_stiffness[1e-10].best
    measured = coarse.parameter_change["hip.stiffness"]
    assert 0.5 < measured / (abs(k[0] - k[1]) / k[0]) < 2.0
    from hopper_pin.viz import gait_table

    assert f"it moves by {measured:.1e} relative" in gait_table(free_stiffness[1e-10])


def test_free_parameter_at_loose_tolerance_reports_no_root(gaits):
    problem = GaitProblem(hp.load("chls"), (("xdot", 5.0),), ("hip.stiffness",))
    from hopper_pin.gaits.solver import NewtonStatus, newton_free_parameter

    res = newton_free_parameter(problem, problem.unknowns(gaits["chls"].best.apex))
    assert res.status is NewtonStatus.NO_ROOT and "tighten --rtol" in res.message
    assert res.u[-1] == pytest.approx(8.8456, abs=1e-3)  # the vertex, though drift keeps it below 0


def test_chls_round_foot_reproduces_the_paper_from_table_two():
    hopper = hp.load("chls", overrides={"foot.radius": 0.05})
    start = hopper.layout.section(np.array(TABLE_II["chls"]))
    problem = GaitProblem(hopper, (("xdot", 5.0),))
    res = newton(problem, problem.unknowns(start))
    assert res.success, res.message
    result = hp.find_gait(hopper, 5.0, guess=problem.apex(res.u))
    lead = result.best.eigen.values[:2]
    assert np.allclose(np.abs(lead.imag), 0.0)
    assert tuple(np.round(lead.real, 3)) == CHLS_LEADING_EIGENVALUES_TEXT


def test_problem_validation(models):
    with pytest.raises(ValueError, match="hip.law"):
        GaitProblem(models["chls"], (("xdot", 5.0),), ("hip.law",))
    with pytest.raises(ValueError, match="unknown apex coordinate"):
        GaitProblem(models["chls"], (("ydot", 5.0),))
    with pytest.raises(ValueError, match="rho"):
        newton(GaitProblem(models["chls"], (("xdot", 5.0),)), np.zeros(5), rho=1.5)


def _cli(*args):
    return run_cli("find-gait", "--quiet", *args)


def test_cli_finds_utcs_and_json_validates(tmp_path):
    jsonschema = pytest.importorskip("jsonschema")
    out = _cli("--model", "utcs", "--json", str(tmp_path / "g.json"))
    assert out.returncode == 0, out.stderr
    assert "energy direction" in out.stdout and "fixed point at apex" in out.stdout
    data = json.loads((tmp_path / "g.json").read_text())
    schema = json.loads((ROOT / "hopper_pin" / "io" / "schemas" / "gait_result.schema.json").read_text())
    jsonschema.validate(data, schema)
    assert data["version"] == hp.__version__ and data["settings"]["speed"] == 5.0
    readme = (ROOT / "docs" / "howto" / "files.md").read_text()  # the result files how-to
    for key in schema["properties"]:
        assert f"`{key}`" in readme, key


def test_cli_guess_from_a_results_file(tmp_path):
    first = _cli("--model", "chls", "--json", str(tmp_path / "a.json"))
    assert first.returncode == 0
    again = _cli("--model", "chls", "--guess", str(tmp_path / "a.json"), "--json", str(tmp_path / "b.json"))
    assert again.returncode == 0
    b = json.loads((tmp_path / "b.json").read_text())
    assert b["tried"][0]["origin"] == "guess" and b["fixed_points"][0]["newton"]["nit"] == 0
    (tmp_path / "bad.json").write_text("[]")
    assert _cli("--model", "chls", "--guess", str(tmp_path / "bad.json")).returncode == 2
    missing = _cli("--model", "chls", "--guess", str(tmp_path / "missing.json"))
    assert missing.returncode == 2 and "missing.json: no such file" in missing.stderr


def test_cli_exit_1_when_no_fixed_point_is_found():
    out = _cli("--model", "chls", "--guess", "0.6,0,0,5,-1.0,9.0", "--max-iter", "1")
    assert out.returncode == 1
    assert "no fixed point" in out.stdout and "guess" in out.stdout


@pytest.mark.parametrize(
    "args,expected",
    [
        (["--rho", "0"], "--rho"),
        (["--guess", "a,b"], "--guess"),
        (["--free", "hip.law"], "--free hip.law"),
        (["--eps", "-1"], "--eps"),
        (["--max-iter", "-2"], "--max-iter"),
    ],
)
def test_cli_bad_arguments_exit_2(args, expected):
    out = _cli(*args)
    assert out.returncode == 2
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and expected in lines[0]


def test_fixing_another_coordinate(gaits):
    """Holding theta at its fixed-point value leaves the same cycle as the solution."""
    fp = gaits["chls"].best
    result = hp.find_gait(hp.load("chls"), 5.0, guess=fp.apex, fix={"theta": float(fp.apex[1])})
    assert result.success
    np.testing.assert_allclose(result.best.apex, fp.apex, atol=1e-8)
    assert result.settings["fixed"] == {"xdot": 5.0, "theta": float(fp.apex[1])}


def test_cli_fix_option_errors():
    out = _cli("--fix", "zz=1")
    assert out.returncode == 2 and "--fix" in out.stderr


def test_points_whose_speed_does_not_come_back_are_not_cycles():
    """CHLS with a 15 kg trunk: the scan finds a pitched fixed point of the map that loses 8.6 J per
    cycle beside the near-passive cycle; the cycle is ranked first and the other is not a cycle."""
    result = hp.find_gait(hp.load("chls", overrides={"trunk.mass": 15.0}), 5.0, analysis="fixed_point")
    assert result.success and result.status == "found" and len(result.fixed_points) == 2
    cycle, other = result.fixed_points
    assert cycle.passive and abs(cycle.speed_mismatch) < 1e-3 and abs(cycle.apex[1]) < 1e-3
    assert round(cycle.energy_change, 4) == -0.0098
    assert (
        not other.passive
        and round(other.speed_mismatch, 3) == -0.116
        and round(other.energy_change, 1) == -8.6
    )
    assert result.cycles == [cycle]
    # with a bound that excludes both, nothing is a cycle: exit status 1 from the command
    strict = hp.find_gait(hp.load("chls", overrides={"trunk.mass": 15.0}), 5.0, analysis="fixed_point",
                          max_speed_mismatch=1e-5, guess=cycle.apex)  # fmt: skip
    assert not strict.success and strict.status == "not_passive" and not strict.best.passive
    out = _cli("--model", "chls", "--set", "trunk.mass=15", "--guess", ",".join(map(str, other.apex)))
    assert out.returncode == 1 and "NOT A CYCLE" in out.stdout and "no passive cycle" in out.stdout


def test_energy_neutral_cycle_is_the_root_of_the_liftoff_stretch_along_a_branch(free_stiffness):
    """Two formulations of the energy-neutral CHLS cycle agree: the vertex of the speed balance
    (the free-parameter search) and the located sign change of the leg's stretch at liftoff on
    the branch in K_h (continuation, label EN), where both losses vanish."""
    from hopper_pin.continuation import GaitBranch, branch_rows, continue_branch

    hopper = hp.load("chls")
    start = hp.find_gait(hopper, 5.0, tolerances=Tolerances(1e-10, 1e-11), analysis="fixed_point")
    problem = GaitBranch(hopper, "hip.stiffness", 5.0, rtol=1e-10, atol=1e-11)
    branch = continue_branch(problem, problem.start(start.x), direction=-1, ds=0.2, max_points=6)
    (en,) = [r for r in branch_rows(problem, branch) if r["label"] == "EN"]
    k = free_stiffness[1e-10].best.parameters["hip.stiffness"]
    assert abs(en["value"] - k) < 1e-6 * k
    assert abs(en["impact_loss"]) < 1e-9 and abs(en["liftoff_loss"]) < 1e-9
    assert abs(en["speed_mismatch"]) < 1e-9 and abs(en["liftoff_stretch"]) < 1e-9
