"""Bodies with several feet: the models, the physics of the contact modes, the sections and
their maps, and the gaits against independent formulations (``reference_walkers.py``)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import reference_walkers as ref

from hopper_pin.cli import main
from hopper_pin.dynamics.contacts import ContactDynamics
from hopper_pin.errors import HopperModelError, InputError
from hopper_pin.gaits.body_gaits import find_body_gait
from hopper_pin.gaits.body_starts import search_start
from hopper_pin.hybrid.sections import Section, Symmetry
from hopper_pin.hybrid.strides import TOUCH_TOLERANCE, StrideWalk
from hopper_pin.maps.stride_map import BodySection, StrideMap
from hopper_pin.model.body import load_body

EXAMPLES = Path(__file__).resolve().parent.parent / "robots" / "examples"
COMPASS = EXAMPLES / "compass_gait.urdf"
SLIP = EXAMPLES / "slip_biped.urdf"
QUADRUPED = EXAMPLES / "bounding_quadruped.urdf"
RUN_ATTACK = {"left.attack": ref.ATTACK_RUN, "right.attack": ref.ATTACK_RUN}


def stored(body):
    start = search_start(body)
    return find_body_gait(body, start.guess, section=start.section, mode=start.mode, fix=start.fix,
                          symmetry=start.symmetry)  # fmt: skip


@pytest.fixture(scope="module")
def compass():
    body = load_body(COMPASS)
    return body, stored(body)


@pytest.fixture(scope="module")
def pronk():
    body = load_body(QUADRUPED)
    return body, stored(body)


@pytest.fixture(scope="module")
def slip_walk():
    body = load_body(SLIP)
    return body, stored(body)


# ---------------------------------------------------------------- the models


def test_example_bodies_load_as_their_files_say():
    compass, slip, quad = load_body(COMPASS), load_body(SLIP), load_body(QUADRUPED)
    assert compass.n_base == 2 and compass.q_names == ("x", "z", "left_hip", "right_hip")
    assert compass.massless == () and compass.slope == pytest.approx(np.deg2rad(3.0))
    assert slip.n_base == 2 and set(slip.massless) == {2, 3, 4, 5}
    assert {f.name: f.attack for f in slip.feet} == {"left": 0.36652, "right": 0.36652}
    assert quad.n_base == 3 and quad.foot_names == ("front", "back")
    assert quad.values["trunk.mass"] == 20.865 and quad.values["front.attack"] == 0.3997
    M = ContactDynamics(compass).mass_matrix(np.zeros(4))
    assert np.allclose(np.diag(M), [20.0, 20.0, 1.25, 1.25])
    assert load_body(SLIP, {"ground.slope": 0.1}).model.gravity.linear == pytest.approx(
        9.81 * np.array([np.sin(0.1), 0, -np.cos(0.1)])
    )


BAD = {
    "foot_on_a_missing_link": (
        lambda t: t.replace('link="left_leg" radius', 'link="nowhere" radius', 1),
        "no such link",
    ),
    "two_feet_one_name": (lambda t: t.replace('name="right"', 'name="left"', 1), "two feet named 'left'"),
    "a_foot_that_never_leaves_the_ground": (
        lambda t: t.replace('link="left_leg" radius', 'link="base_x_link" radius', 1),
        "could never leave the ground",
    ),
    "two_feet_on_one_link": (
        lambda t: t.replace(
            'link="right_leg" radius="0" xyz="0 0 -1"', 'link="left_leg" radius="0" xyz="0 0 -0.5"', 1
        ),
        "redundant contact set",
    ),
    "slope_of_90_degrees": (
        lambda t: t.replace('slope="0.05235987755982988"', 'slope="1.6"'),
        "|slope| < pi/2",
    ),
    "attack_on_a_massive_leg": (
        lambda t: t.replace("</robot>", '<hopper:attack foot="left" joint="left_hip" angle="0.2"/></robot>'),
        "moves mass",
    ),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_body_files_give_one_line_naming_the_file(tmp_path, case):
    edit, expected = BAD[case]
    text = edit(COMPASS.read_text())
    path = tmp_path / "bad.urdf"
    path.write_text(text)
    with pytest.raises(HopperModelError) as err:
        load_body(path)
    msg = str(err.value)
    assert expected in msg and str(path) in msg and "\n" not in msg


def test_bad_sections_symmetries_and_slopes_name_the_option():
    body = load_body(COMPASS)
    with pytest.raises(InputError, match="--section: 'middle' is not a foot"):
        Section.parse("touchdown:middle", body)
    with pytest.raises(InputError, match="--section: expected apex"):
        Section.parse("apex:left", body)
    with pytest.raises(InputError, match="--symmetry: 'middle' is not a foot"):
        Symmetry.parse("left=middle", body)
    with pytest.raises(HopperModelError, match="parameter ground.slope"):
        load_body(COMPASS, {"ground.slope": 1.6})


@pytest.mark.parametrize(
    "args, expected",
    [
        (["--section", "touchdown:middle"], "'middle' is not a foot"),
        (["--symmetry", "left=middle"], "'middle' is not a foot"),
        (["--stance", "left,middle"], "--stance: 'middle' is not a foot"),
        (["--section", "midstance:left", "--stance", "right"], "--stance: the section foot 'left'"),
        (["--fix", "nothing=1"], "unknown section coordinate 'nothing'"),
        (["--speed", "1.1", "--fix", "xdot=1.2"], "two forward speeds"),
    ],
)
def test_find_gait_on_a_body_refuses_bad_options_in_one_line(capsys, args, expected):
    assert main(["find-gait", "--urdf", str(COMPASS), *args]) == 2
    err = capsys.readouterr().err.strip()
    assert expected in err and "\n" not in err


def test_a_hopper_refuses_the_options_of_bodies(capsys):
    assert main(["find-gait", "--model", "chls", "--symmetry", "left=right"]) == 2
    assert "--symmetry" in capsys.readouterr().err


# ---------------------------------------------------------------- physics of the modes


def test_the_compass_gaits_impact_balances_momentum_and_releases_the_old_stance_foot(compass):
    body, gait = compass
    touchdown = next(e for e in gait.stride.events if e.kind == "touchdown")
    assert touchdown.feet == ("left",) and touchdown.released == ("right",) and touchdown.mode == {"left"}
    dyn = ContactDynamics(body)
    n = body.nq
    q, v_minus, v_plus = touchdown.before[:n], touchdown.before[n:], touchdown.after[n:]
    M, _, J, _ = dyn.terms(q, v_plus, ("left",))
    impulse = np.array(touchdown.impulses["left"])
    assert np.allclose(M @ (v_plus - v_minus), J.T @ impulse, atol=1e-10)
    assert np.allclose(J @ v_plus, 0.0, atol=1e-12)
    assert impulse[1] > 0
    J_old = dyn.terms(q, v_plus, ("right",))[2]
    assert (J_old @ v_plus)[1] > 0, "the released foot moves away from the ground"
    assert touchdown.energy_change < 0
    assert gait.impact_loss == pytest.approx(touchdown.energy_change)


def test_event_conditions_hold_at_every_event(slip_walk, pronk, compass):
    for body, gait in (slip_walk, pronk, compass):
        walk = StrideWalk(
            body,
            Section.parse(gait.section, body),
            symmetry=gait.symmetry and Symmetry.parse(gait.symmetry, body),
        )
        dyn = walk.dyn
        for e in gait.stride.events:
            for foot in e.feet:
                k = body.foot_names.index(foot)
                if e.kind == "touchdown":
                    assert abs(walk.height(e.before, k)) < 1e-9
                elif e.kind == "liftoff":
                    before = frozenset(e.mode | set(e.feet))
                    lam = dyn.solve(e.before, before)[1]
                    assert abs(lam[2 * dyn.ordered(before).index(foot) + 1]) < 1e-6
            if e.kind == "apex":
                assert abs(e.before[body.nq + 1]) < 1e-9


def test_conservative_bodies_keep_their_energy_through_every_mode(slip_walk, pronk):
    for body, gait in (slip_walk, pronk):
        dyn = ContactDynamics(body)
        stride = gait.stride
        assert all(abs(e.energy_change) < 1e-9 for e in stride.events)
        assert dyn.energy(stride.y1) == pytest.approx(dyn.energy(stride.y0), abs=1e-6)


def test_held_massless_legs_touch_down_at_their_attack_angle(slip_walk):
    body, gait = slip_walk
    dyn = ContactDynamics(body)
    for e in gait.stride.events:
        if e.kind == "touchdown":
            for foot in e.feet:
                assert dyn.leg_angle(e.before[: body.nq], foot) == pytest.approx(
                    body.foot(foot).attack, abs=1e-12
                )


def test_the_swing_foot_touches_down_only_ahead_of_the_stance_foot(compass):
    body, gait = compass
    dyn = ContactDynamics(body)
    touchdown = next(e for e in gait.stride.events if e.kind == "touchdown")
    contacts = dyn.points(touchdown.before[: body.nq])[1]
    assert contacts[0, 0] > contacts[1, 0] + 0.5, "left (touching down) is a step ahead of right"


def test_the_pronks_map_is_continuous_across_the_order_of_near_simultaneous_touchdowns(pronk):
    body, gait = pronk
    P = StrideMap(BodySection(body, Section.parse("apex", body), frozenset()))
    theta = gait.names.index("theta")
    at = P(gait.x)
    for delta in (1e-5, 1e-6, 1e-7):
        ahead, behind = gait.x.copy(), gait.x.copy()
        ahead[theta] += delta
        behind[theta] -= delta
        orders = [[e.feet for e in P.stride(s).events if e.kind == "touchdown"] for s in (ahead, behind)]
        assert orders == [[("back",), ("front",)], [("front",), ("back",)]]
        assert np.abs(P(ahead) - at).max() < 50 * delta and np.abs(P(behind) - at).max() < 50 * delta
    assert TOUCH_TOLERANCE < 1e-7


# ---------------------------------------------------------------- gaits against the references


def test_compass_gait_agrees_with_an_independent_formulation(compass):
    body, gait = compass
    r = ref.compass_gait_fixed_point(ref.SLOPE)
    names = dict(zip(gait.names, gait.x))
    ours = np.array([names["right_hip"], names["left_hip"], names["right_hipdot"], names["left_hipdot"]])
    assert np.allclose(ours, r["state"], atol=1e-7)
    assert np.allclose(np.sort_complex(gait.multipliers), np.sort_complex(r["multipliers"]), atol=1e-5)
    assert gait.trivial == 4 and gait.stable
    assert gait.period == pytest.approx(r["period"], rel=1e-8)
    assert gait.impact_loss == pytest.approx(-r["energy_loss"], rel=1e-7)
    goswami = ref.toolkit_to_goswami(ours)
    assert np.allclose(goswami, [-0.3234, 0.2187, -0.3772, -1.0918], atol=6e-4)
    assert gait.gait_name == "walk"


def test_slip_running_agrees_with_an_independent_formulation():
    body = load_body(SLIP, RUN_ATTACK)
    half = find_body_gait(body, [1.0, 4.5], section="apex", fix={"z": 1.0}, symmetry="left=right")
    r = ref.slip_run_fixed_point(1.0, ref.ATTACK_RUN)
    assert half.x[1] == pytest.approx(r["state"][1], rel=1e-8)
    mu = sorted(abs(m) for m in half.multipliers)
    assert mu[0] == pytest.approx(r["multiplier"], abs=1e-5) and mu[1] == pytest.approx(1.0, abs=1e-6)
    assert half.period == pytest.approx(r["period"], rel=1e-8)
    assert half.energy == pytest.approx(r["energy"], rel=1e-9)
    full = find_body_gait(body, half.x, section="apex", fix={"z": 1.0})
    assert full.x == pytest.approx(half.x, abs=1e-9)
    assert min(abs(m) for m in full.multipliers) == pytest.approx(mu[0] ** 2, abs=1e-5)
    assert half.gait_name == full.gait_name == "run"
    assert sorted(half.footfalls.duty_factors.values()) == pytest.approx(
        sorted(full.footfalls.duty_factors.values())
    )


def test_slip_walking_agrees_with_an_independent_formulation():
    r = ref.slip_walk_fixed_point(820.0, ref.ATTACK_WALK)
    z, xd, _ = r["state"]
    body = load_body(SLIP, {"left.attack": ref.ATTACK_WALK, "right.attack": ref.ATTACK_WALK})
    guess = [z, 0.0, z, xd, 0.0, -xd / z, 0.0]
    gait = find_body_gait(body, guess, section="midstance:left", speed=xd, symmetry="left=right")
    assert gait.success and gait.x[0] == pytest.approx(z, abs=1e-8)
    assert gait.energy == pytest.approx(820.0, rel=1e-9)
    pair = sorted(gait.multipliers, key=lambda m: abs(m - 1.0))[1:]
    assert np.allclose(np.sort_complex(pair), np.sort_complex(r["multipliers"]), atol=1e-5)
    assert gait.gait_name == "walk" and not gait.stable


def test_the_pronk_is_named_and_periodic(pronk):
    _, gait = pronk
    assert gait.success and gait.gait_name == "pronk" and gait.closure < 1e-7
    assert [e.feet for e in gait.stride.events if e.kind == "touchdown"] == [("front", "back")]


def test_find_gait_on_a_body_writes_its_json(tmp_path, capsys):
    out = tmp_path / "walk.json"
    assert main(["find-gait", "--urdf", str(COMPASS), "--json", str(out)]) == 0
    text = capsys.readouterr().out
    assert "gait: walk" in text and "stable" in text and "multipliers of the map: 3, and 4 below" in text
    data = json.loads(out.read_text())
    assert data["kind"] == "body_gait" and data["gait"] == "walk" and data["section"] == "touchdown:right"
    assert data["symmetry"] == "left=right" and data["robot"]["sha256"] and data["footfalls"]["events"]
    assert len(data["multipliers"]) == 3 and data["trivial_multipliers"] == 4


WALKER = EXAMPLES / "simplest_walker.urdf"


def test_the_simplest_walker_approaches_garcias_massless_limit():
    """Both period-one gaits at slope 0.009 with feet of 1e-5 the hip's mass lie within that
    ratio of Garcia's (the fixed points move linearly in it, by 0.15 and 0.56 times it)."""
    ratio = 1e-5
    ref_long = ref.garcia_fixed_point([0.2003, -0.1998])
    body = load_body(WALKER, {"left_leg.mass": ratio, "right_leg.mass": ratio})
    gait = stored(body)
    names = dict(zip(gait.names, gait.x))
    stance = np.array([names["right_hip"], names["right_hipdot"]])
    assert np.allclose(stance, ref_long["state"], atol=ratio)
    assert np.allclose(np.sort_complex(gait.multipliers), np.sort_complex(ref_long["multipliers"]), atol=2e-3)
    assert (
        gait.period == pytest.approx(ref_long["period"], rel=1e-5)
        and gait.stable
        and gait.gait_name == "walk"
    )
    short = ref.garcia_fixed_point([0.19394, -0.20387])
    th, thd = short["state"]
    guess = [np.cos(th), -th, th, -thd * np.cos(th), -thd * np.sin(th), thd * np.cos(2 * th), thd]
    other = find_body_gait(body, guess, section="touchdown:right", symmetry="left=right", monodromy=False)
    assert other.success and other.period == pytest.approx(short["period"], rel=1e-5)
    assert other.x[other.names.index("right_hip")] == pytest.approx(th, abs=ratio)


def test_a_bound_with_the_front_leg_found():
    body = load_body(QUADRUPED, {"back.attack": 0.5, "front.attack": 0.48})
    gait = find_body_gait(body, [0.365, 0.0, 2.0, 0.16937], section="apex", speed=2.0, fix={"thetadot": 0.16937},
                          free="front.attack")  # fmt: skip
    assert gait.success and gait.closure < 1e-8 and gait.gait_name == "bound"
    assert 0.4 < gait.parameters["front.attack"] < 0.55
    assert [e.feet for e in gait.stride.events if e.kind == "touchdown"] == [("back",), ("front",)]


def test_a_state_that_comes_back_running_backward_is_no_gait():
    body = load_body(QUADRUPED, {"back.attack": 0.5, "front.attack": 0.3269137})
    gait = find_body_gait(
        body, [0.4136987, 0.0367392, 1.0, 0.3734328], section="apex", speed=1.0, monodromy=False
    )
    assert not gait.success and "not a cycle" in gait.message and gait.closure > 1.0


def test_a_bodys_result_file_is_a_start_and_is_read_strictly(tmp_path, capsys):
    out = tmp_path / "walk.json"
    assert main(["find-gait", "--urdf", str(COMPASS), "--analysis", "fixed_point", "--json", str(out)]) == 0
    capsys.readouterr()
    again = tmp_path / "again.json"
    assert main(["find-gait", "--urdf", str(COMPASS), "--guess", str(out), "--analysis", "fixed_point",
                 "--json", str(again)]) == 0  # fmt: skip
    first, second = json.loads(out.read_text()), json.loads(again.read_text())
    assert second["nit"] == 0 and second["state"] == pytest.approx(first["state"], abs=1e-12)
    assert second["section"] == first["section"] and second["symmetry"] == first["symmetry"]
    capsys.readouterr()
    for field, value in (
        ("state", {**first["state"], "z": "0.9"}),
        ("section", "touchdown:middle"),
        ("fixed", ["x"]),
    ):
        bad = tmp_path / f"bad_{field}.json"
        bad.write_text(json.dumps({**first, field: value}))
        assert main(["find-gait", "--urdf", str(COMPASS), "--guess", str(bad)]) == 2
        err = capsys.readouterr().err.strip()
        assert str(bad) in err and "\n" not in err


@pytest.mark.parametrize(
    "args, words",
    [
        (["--contact", "bilateral"], "the stride ends with the feet left, right down"),
        (["--speed", "1.0", "--analysis", "fixed_point"], "its speed is no free choice"),
    ],
)
def test_searches_that_find_no_cycle_say_why_and_exit_1(capsys, args, words):
    assert main(["find-gait", "--urdf", str(COMPASS), *args]) == 1
    assert words in capsys.readouterr().out


def test_a_walker_with_its_speed_held_finds_its_slope(capsys):
    assert main(["find-gait", "--urdf", str(COMPASS), "--speed", "1.1", "--free", "ground.slope",
                 "--analysis", "fixed_point"]) == 0  # fmt: skip
    out = capsys.readouterr().out
    assert "ground.slope = 0.0779" in out and "periodic" in out


def test_a_malformed_stored_start_names_the_element(tmp_path, capsys):
    text = COMPASS.read_text().replace('symmetry="left=right"', 'symmetry="left=right" fix="xdot=fast"')
    path = tmp_path / "walker.urdf"
    path.write_text(text)
    assert main(["find-gait", "--urdf", str(path)]) == 2
    err = capsys.readouterr().err.strip()
    assert "<hopper:guess fix=...>" in err and str(path) in err and "\n" not in err


def test_continue_takes_parameters_that_move_together_and_refuses_a_start_outside_its_bounds(
    tmp_path, capsys
):
    argv = [
        "continue",
        "--urdf",
        str(SLIP),
        "--param",
        "left_leg.stiffness,right_leg.stiffness",
        "--out",
        str(tmp_path),
    ]
    assert main([*argv, "--from", "1", "--to", "100"]) == 2
    assert "lies outside [1, 100]" in capsys.readouterr().err
    # one leg's stiffness alone would change the body the half stride's relabeling assumes
    one = ["continue", "--urdf", str(SLIP), "--param", "left_leg.stiffness", "--out", str(tmp_path)]
    assert main([*one, "--from", "10000", "--to", "30000"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "breaks the symmetry left=right" in err


def test_a_relabeling_that_is_no_symmetry_is_refused_and_the_full_stride_can_be_asked_for(capsys):
    assert main(["find-gait", "--urdf", str(COMPASS), "--set", "left_leg.mass=8"]) == 2
    err = capsys.readouterr().err
    assert "is no symmetry" in err and "<hopper:guess symmetry" in err
    assert main(["find-gait", "--urdf", str(QUADRUPED), "--symmetry", "front=back"]) == 2
    assert "is no symmetry" in capsys.readouterr().err
    assert main(["find-gait", "--urdf", str(COMPASS), "--set", "left_leg.mass=8", "--symmetry", "none",
                 "--analysis", "fixed_point"]) in (0, 1)  # fmt: skip
    assert "map: full stride" in capsys.readouterr().out


def test_a_free_parameter_without_a_held_coordinate_is_refused(capsys):
    assert main(["find-gait", "--urdf", str(COMPASS), "--free", "ground.slope"]) == 2
    assert "hold one more" in capsys.readouterr().err


@pytest.mark.slow  # a short branch of central-difference Jacobians
def test_the_compass_gait_period_doubles_where_the_independent_reference_says(tmp_path, capsys):
    """The period doubling in slope, located by ``hopper continue``: the independent formulation's
    multiplier passes -1 within 2e-6 rad of it."""
    argv = ["continue", "--urdf", str(COMPASS), "--set", "ground.slope=0.074", "--param", "ground.slope",
            "--direction", "up", "--from", "0.07", "--to", "0.08", "--ds", "0.005", "--max-points", "8",
            "--out", str(tmp_path), "--quiet"]  # fmt: skip
    assert main(argv) == 0
    out = capsys.readouterr().out
    value = float(out.split("PD at ground.slope = ")[1].split(":")[0])
    below, above = (ref.compass_gait_fixed_point(value + d)["multipliers"] for d in (-2e-6, 2e-6))
    assert min(below.real) > -1.0 > min(above.real)
    rows = json.loads((tmp_path / "branch.json").read_text())["rows"]
    assert all(r["periodic"] and r["gait"] == "walk" for r in rows)


def test_view_shows_a_bodys_result_file_of_its_own_robot(tmp_path, capsys):
    result = tmp_path / "bound.json"
    assert main(["find-gait", "--urdf", str(QUADRUPED), "--set", "back.attack=0.5", "--set", "front.attack=0.48",
                 "--guess", "0.365,0,2,0.16937", "--speed", "2", "--fix", "thetadot=0.16937", "--free", "front.attack",
                 "--analysis", "fixed_point", "--json", str(result)]) == 0  # fmt: skip
    page = tmp_path / "bound.html"
    assert main(["view", "--result", str(result), "--html", str(page), "--cycles", "1"]) == 0
    assert "bound: the periodic orbit" in capsys.readouterr().out and page.stat().st_size > 10_000
    branch = tmp_path / "branch.json"
    branch.write_text(json.dumps({"kind": "body_branch", "rows": []}))
    assert main(["view", "--result", str(branch), "--html", str(page)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "a body's branch file" in err
