"""``hopper view`` and ``hopper plot`` on bodies with several feet: the offline page of the compass
gait (self-contained, every leg drawn and animated, the ground tilted by the slope, no server),
the recorded motion closing on the fixed point, the SLIP biped's four figures and bad input."""

import base64
import re
import shutil
import subprocess
from pathlib import Path

import matplotlib.image as mpimg
import numpy as np
import pinocchio as pin
import pytest
import umsgpack
from conftest import run_cli

from hopper_pin.cli.body_view import recorded_gait
from hopper_pin.cli.command import parse
from hopper_pin.model.body import X, load_body
from hopper_pin.viz import body_scene
from hopper_pin.viz.body_motion import BodyMotion
from hopper_pin.viz.body_scene import slope_rotation

EXAMPLES = Path(__file__).resolve().parent.parent / "robots" / "examples"
COMPASS = str(EXAMPLES / "compass_gait.urdf")
SLIP = str(EXAMPLES / "slip_biped.urdf")


def _commands(html: str) -> list[dict]:
    blobs = re.findall(r"data:application/octet-binary;base64,([A-Za-z0-9+/=]+)", html)
    return [umsgpack.unpackb(base64.b64decode(b)) for b in blobs]


@pytest.fixture(scope="module")
def compass_page(tmp_path_factory):
    """The compass gait's page written by ``hopper view --html`` (any Meshcat server it started
    fails the run), its printed line and its scene commands."""
    page = tmp_path_factory.mktemp("body_view") / "compass.html"
    with pytest.MonkeyPatch.context() as mp:

        def no_server(*_):
            raise AssertionError("--html started a Meshcat server")

        mp.setattr("hopper_pin.viz.scene.MeshcatServer.__enter__", no_server)
        mp.setattr("meshcat.visualizer.ViewerWindow.__init__", no_server)  # meshcat's own server
        out = run_cli("view", "--urdf", COMPASS, "--cycles", "2", "--fps", "25", "--html", str(page))
    assert out.returncode == 0, out.stderr
    html = page.read_text()
    return out.stdout, html, _commands(html)


def _geometry(body):
    geom = pin.buildGeomFromUrdfString(body.model, body.urdf, pin.GeometryType.VISUAL)
    return [(g.name, int(g.parentJoint)) for g in geom.geometryObjects]


def test_the_compass_page_is_self_contained_with_one_animated_track_per_visual(compass_page):
    stdout, html, commands = compass_page
    assert (
        "compass_gait: walk: the periodic orbit, one stride" in stdout
        and "two relabeled half strides" in stdout
    )
    frames = int(re.search(r"; (\d+) frames", stdout).group(1))
    assert "MeshCat.Viewer" in html
    assert not re.search(r"(src|href)=[\"']https?://", html)  # nothing fetched from a network
    anims = [c for c in commands if c["type"] == "set_animation"]
    assert len(anims) == 1
    clips = {a["path"]: a["clip"] for a in anims[0]["animations"]}
    body = load_body(COMPASS)
    visuals = {f"/meshcat/{body_scene.ROBOT}/visuals/{name}": joint for name, joint in _geometry(body)}
    animated = {p for p in clips if p.startswith(f"/meshcat/{body_scene.ROBOT}/")}
    assert animated == set(visuals)  # every visual of every link, once
    spread = {}
    for path in visuals:
        position = next(t for t in clips[path]["tracks"] if t["name"] == ".position")
        assert len(position["keys"]) == frames
        spread[path] = np.ptp([k["value"][0] for k in position["keys"]])
    # the legs swing relative to the followed base: a real animation of each leg
    leg_visuals = [p for p, j in visuals.items() if j != 2]
    assert leg_visuals and all(spread[p] > 0.05 for p in leg_visuals)
    for foot in body.foot_names:
        arrow = clips[f"/meshcat/{body_scene.ARROWS}/{foot}"]
        scale = next(t for t in arrow["tracks"] if t["name"] == ".scale")
        lengths = np.array([k["value"][1] for k in scale["keys"]])
        assert lengths.max() > 0.1 and lengths.min() < 1e-5  # a force in stance, none in the swing


def test_every_leg_of_the_compass_is_drawn(compass_page):
    _, _, commands = compass_page
    drawn = {c["path"] for c in commands if c["type"] == "set_object"}
    body = load_body(COMPASS)
    geometry = _geometry(body)
    for foot in body.feet:
        joints = {i + 1 for i in foot.chain} | {foot.joint}
        leg = [name for name, joint in geometry if joint in joints]
        assert leg, foot.name
        for name in leg:
            assert f"/meshcat/{body_scene.ROBOT}/visuals/{name}" in drawn
    assert any(p.startswith(f"/meshcat/{body_scene.GROUND}/") for p in drawn)
    assert f"/meshcat/{body_scene.TRACE}" in drawn


def test_the_ground_is_tilted_by_the_slope_and_the_world_is_level(compass_page):
    _, _, commands = compass_page
    body = load_body(COMPASS)
    tilt = [
        c
        for c in commands
        if c["type"] == "set_transform" and c["path"] == f"/meshcat/{body_scene.GROUND_FRAME}"
    ]
    assert len(tilt) == 1
    T = np.array(tilt[0]["matrix"]).reshape(4, 4).T  # Meshcat's matrices are column-major
    np.testing.assert_allclose(T, slope_rotation(body.slope), atol=1e-7)
    along = T[:3, :3] @ [1.0, 0.0, 0.0]
    assert body.slope == pytest.approx(0.05235987755982988)
    assert np.arctan2(-along[2], along[0]) == pytest.approx(body.slope, abs=1e-7)  # descending in +x
    gravity = T[:3, :3] @ body.model.gravity.linear  # the model's gravity is the ground frame's
    np.testing.assert_allclose(gravity, [0.0, 0.0, -body.gravity], atol=1e-5)


@pytest.fixture(scope="module")
def compass_gait():
    """The compass gait as ``hopper view`` finds and records it: (gait, body, map, stride)."""
    return recorded_gait(parse(["view", "--urdf", COMPASS, "--html", "unused.html"]).settings.search)


def test_the_frames_at_the_section_times_come_back_to_the_fixed_point(compass_gait):
    """The state at each section time is the walk's own end state (the whole state, the
    relabeled fixed point a half stride further), and the positions are continuous there."""
    gait, body, P, stride = compass_gait
    sym = P.symmetry
    motion = BodyMotion.periodic(body, stride, sym, 2)
    T, advance = stride.period, stride.y1[X] - stride.y0[X]
    times = motion.section_times()
    np.testing.assert_allclose(times, T * np.arange(5), rtol=0, atol=1e-12)
    y0, mode0 = motion.state(0.0)
    np.testing.assert_allclose(y0, stride.y0, rtol=0, atol=1e-12)
    assert mode0 == frozenset({"right"})
    y1, mode1 = motion.state(T)
    np.testing.assert_allclose(y1, stride.y1, rtol=0, atol=1e-9)  # the walk ends where the next half starts
    assert mode1 == frozenset({"left"}) == stride.mode1
    np.testing.assert_allclose(P.section.reduce(sym.state(y1)), gait.x, rtol=0, atol=1e-9)  # relabeled: x
    n = body.nq
    for k in range(1, 4):
        before, _ = motion.state(k * T - 1e-9)
        after, mode = motion.state(k * T)
        np.testing.assert_allclose(before[:n], after[:n], atol=1e-8)  # positions do not jump
        expected = sym.state(stride.y0) if k % 2 else stride.y0.copy()
        expected[X] += k * advance
        np.testing.assert_allclose(after, expected, rtol=0, atol=1e-8)
        assert mode == (frozenset({"left"}) if k % 2 else frozenset({"right"}))
    frames = motion.frames(30.0)
    assert np.all(np.diff(frames.t) > 0) and frames.t[-1] < motion.t1
    np.testing.assert_allclose(frames.y[0], stride.y0, atol=1e-12)
    stance = np.array([[f in m for f in body.foot_names] for m in frames.modes])
    assert np.all(stance.sum(axis=1) == 1)  # the compass walks on one foot at a time
    assert np.all(frames.grf[stance][:, 1] > 0) and np.all(frames.grf[~stance] == 0)


def test_the_open_loop_walks_on_from_each_end(compass_gait):
    """The open loop runs each half stride from the relabeled end of the one before, time and x
    going on; from the (stable) fixed point every half stride starts on it again."""
    gait, body, P, stride = compass_gait
    motion = BodyMotion.open_loop(body, P.walk, stride, 2)
    assert len(motion.segments) == 4 and motion.fall is None
    for k, seg in enumerate(motion.segments):
        assert seg.start == pytest.approx(k * stride.period, abs=1e-7) and seg.flips == k and seg.shift == 0.0
        y, _ = motion.state(seg.start)
        start = P.symmetry.state(y) if k % 2 else y  # the map's labels again
        np.testing.assert_allclose(P.section.reduce(start), gait.x, rtol=0, atol=1e-8)
        assert y[X] == pytest.approx(k * (stride.y1[X] - stride.y0[X]), abs=1e-8)


def test_the_plot_command_draws_the_slip_bipeds_four_figures(tmp_path):
    out = run_cli("plot", "--urdf", SLIP, "--out", str(tmp_path), "--formats", "png", "--quiet")
    assert out.returncode == 0, out.stderr
    assert "slip_biped: walk, one stride" in out.stdout
    for kind in ("gait", "trajectories", "energy", "forces"):
        path = tmp_path / f"slip_biped_{kind}.png"
        assert f"wrote {path}" in out.stdout
        assert mpimg.imread(path).std() > 0.01, kind  # not a blank canvas


@pytest.mark.parametrize(
    "args, expected",
    [
        (
            ("view", "--urdf", COMPASS, "--section", "touchdown:nofoot", "--html", "x.html"),
            "'nofoot' is not a foot",
        ),
        (("plot", "--urdf", COMPASS, "--section", "touchdown:nofoot"), "'nofoot' is not a foot"),
        (("view", "--urdf", COMPASS, "--result", "r.json"), "--result: not for a body"),
        (("view", "--model", "utcs", "--symmetry", "left=right"), "--symmetry: an option of bodies"),
        (("plot", "--models", "chls", "--stance", "left"), "--stance: an option of bodies"),
        (("plot", "--urdf", SLIP, "--open-loop"), "--open-loop: not for a body"),
    ],
)
def test_bad_input_exits_2_with_one_line(args, expected, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    out = run_cli(*args)
    assert out.returncode == 2
    assert len(out.stderr.strip().splitlines()) == 1 and expected in out.stderr, out.stderr
    assert not (tmp_path / "x.html").exists()


CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")


@pytest.mark.browser
@pytest.mark.skipif(CHROMIUM is None, reason="headless Chromium not installed (Debian package chromium)")
def test_the_compass_page_shows_the_walker_on_a_descending_ground_in_chromium(compass_page, tmp_path):
    """In a real browser: the ground (green) descends to the right by about the slope, and the
    stance foot's force (red) is drawn."""
    _, html, _ = compass_page
    page, shot = tmp_path / "compass.html", tmp_path / "compass.png"
    page.write_text(html)
    subprocess.run(
        [CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--no-first-run", "--disable-background-networking",
         f"--user-data-dir={tmp_path / 'profile'}", "--window-size=1000,650", "--virtual-time-budget=1500",
         f"--screenshot={shot}", page.as_uri()],
        check=True, capture_output=True, timeout=120,
    )  # fmt: skip
    rgb = mpimg.imread(shot)[..., :3]
    green = (rgb[..., 1] > rgb[..., 0] + 0.08) & (rgb[..., 1] > rgb[..., 2] + 0.08)
    red = (rgb[..., 0] > 0.6) & (rgb[..., 1] < 0.35) & (rgb[..., 2] < 0.35)
    tops = [int(np.argmax(green[:, c])) for c in (50, rgb.shape[1] - 50)]
    assert green[:, 50].any() and green[:, -50].any()
    assert tops[1] - tops[0] > 10  # the ground's far edge lower on the right: downhill in +x
    assert red.sum() > 200  # the ground force's arrow (and the feet)
