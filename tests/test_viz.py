"""Meshcat view, offline HTML in a real headless Chromium, and the figures."""

import base64
import contextlib
import os
import re
import shutil
import subprocess
import sys
import time
from pathlib import Path

import matplotlib.image as mpimg
import numpy as np
import pytest
import umsgpack

import hopper_pin as hp
from hopper_pin.cli.command import plot_main
from hopper_pin.dynamics.terms import PinocchioDynamics
from hopper_pin.viz.plots import virtual_pivot_point
from hopper_pin.viz.scene import HopperScene, MeshcatServer, frames_from, write_html

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
needs_browser = pytest.mark.skipif(
    CHROMIUM is None and not os.environ.get("HOPPER_REQUIRE_BROWSER"),
    reason="headless Chromium not installed (Debian package chromium; .ci/run installs it)",
)
CHROMIUM_FLAGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]


def test_virtual_pivot_point_is_exact_for_lines_through_a_point(rng):
    vpp = np.array([0.03, 0.42])
    points = rng.uniform(-0.4, 0.4, (30, 2)) + np.array([0.0, -0.5])
    directions = (vpp - points) * rng.uniform(0.2, 3.0, (30, 1)) * rng.choice([-1.0, 1.0], (30, 1))
    np.testing.assert_allclose(virtual_pivot_point(points, directions), vpp, atol=1e-12)
    with pytest.raises(ValueError):
        virtual_pivot_point(points[:1], directions[:1])


def test_virtual_pivot_point_least_squares_matches_brute_force(rng):
    points, directions = rng.normal(size=(8, 2)), rng.normal(size=(8, 2))
    p = virtual_pivot_point(points, directions)
    u = directions / np.linalg.norm(directions, axis=1, keepdims=True)

    def cost(x):
        d = x - points
        return np.sum(np.sum(d * d, axis=1) - np.sum(d * u, axis=1) ** 2)

    for e in 1e-4 * np.eye(2):
        assert cost(p) < cost(p + e) and cost(p) < cost(p - e)


def test_figures_of_one_model(tmp_path, capsys):
    """``hopper plot`` draws a model's figures: not blank, the virtual pivot point reported."""
    assert plot_main(["--models", "chls", "--formats", "png", "--out", str(tmp_path), "--quiet"]) == 0
    assert "chls: one period of the cycle; virtual pivot point 0.0400 m below" in capsys.readouterr().out
    for kind in ("phase", "energy", "trajectories"):
        assert mpimg.imread(tmp_path / f"chls_{kind}.png").std() > 0.01, kind  # not a blank canvas
    assert (tmp_path / "grf.png").stat().st_size > 5000


@pytest.mark.slow  # every model's figures in two formats (the default tier draws one model's)
def test_figures_for_every_model_with_a_cycle(tmp_path, capsys):
    # CHCS with the point foot has no cycle (docs/results/reproduction.md) and would only add a scan
    status = plot_main(["--models", "chls", "utls", "utcs", "utes", "--out", str(tmp_path), "--quiet"])
    out = capsys.readouterr().out
    assert status == 0
    assert "chls: one period of the cycle; virtual pivot point 0.0400 m below" in out
    with_cycle = [m for m in ("chls", "utls", "utcs", "utes") if f"{m}: no cycle" not in out]
    assert with_cycle == ["chls", "utls", "utcs", "utes"]
    for model in with_cycle:
        for kind in ("phase", "energy", "trajectories"):
            for fmt in ("png", "pdf"):
                path = tmp_path / f"{model}_{kind}.{fmt}"
                assert path.stat().st_size > 5000, path
    for fmt in ("png", "pdf"):
        assert (tmp_path / f"grf.{fmt}").stat().st_size > 5000
    png = mpimg.imread(tmp_path / "utcs_phase.png")
    assert png.std() > 0.01  # not a blank canvas


def test_the_view_shows_the_periodic_orbit_repeated(models):
    """One period from the fixed point, repeated a stride further each time: every coordinate
    but x comes back at the seams (to the speed mismatch), unlike the open-loop run."""
    hopper = models["utcs"]
    dyn = PinocchioDynamics(hopper)
    x = hp.find_gait(hopper, analysis="fixed_point").x
    sim = hp.simulate(dyn, x, 1, record=True)
    one = frames_from(sim, dyn, 30.0)
    step = sim.steps[0]
    stride = step.apex.after[0]
    frames = hp.viz.scene.repeat_period(one, 3, step.period, stride)
    n = len(one.t)
    assert len(frames.t) == 3 * n and np.all(np.diff(frames.t) > 0)
    np.testing.assert_array_equal(frames.y[n : 2 * n, 1:], one.y[:, 1:])
    np.testing.assert_allclose(frames.y[2 * n :, 0], one.y[:, 0] + 2 * stride)
    np.testing.assert_allclose(frames.contact[n : 2 * n, 0], one.contact[:, 0] + stride)
    # the seam: the last frame of one period and the first of the next are a frame apart in time
    # and the state there is the apex again (the orbit closes)
    np.testing.assert_allclose(sim.apexes[1][[0, 1, 2, 4, 5]], x[[0, 1, 2, 4, 5]], atol=1e-8)
    assert frames.t[n] - frames.t[n - 1] <= 1 / 30.0 + 1e-12


def test_view_open_loop_is_labelled(tmp_path, capsys):
    from hopper_pin.cli.command import view_main

    assert view_main(["--model", "utcs", "--open-loop", "--quiet", "--html", str(tmp_path / "o.html")]) == 0
    out = capsys.readouterr().out
    assert "utcs: open loop from the fixed point: fell after 4 step(s): hip_on_ground" in out


@pytest.mark.server
def test_a_server_that_does_not_start_is_ended_with_a_one_line_error(tmp_path):
    """A silent server is ended at the startup timeout (TimeoutError), one that exits first is
    reported (ChildProcessError); both are OSErrors, which the commands print in one line."""
    pid = tmp_path / "pid"
    silent = [
        sys.executable,
        "-c",
        f"import os, time; open({str(pid)!r}, 'w').write(str(os.getpid())); time.sleep(60)",
    ]
    with pytest.raises(TimeoutError, match=r"^the Meshcat server did not start within 1 s$"):
        with MeshcatServer(startup_timeout=1.0, command=silent):
            pass
    if pid.exists() and pid.read_text():  # it got as far as writing its pid: it must be gone now
        assert not os.path.exists(f"/proc/{pid.read_text()}")
    with pytest.raises(ChildProcessError, match="exited before it printed its URLs"):
        with MeshcatServer(command=[sys.executable, "-c", "print('zmq_url=tcp://127.0.0.1:1')"]):
            pass


@pytest.fixture(scope="module")
def utcs_html(tmp_path_factory):
    """The offline page of the UTCS gait, and the same scene without the hopper."""
    folder = tmp_path_factory.mktemp("html")
    hopper = hp.load("utcs")
    dyn = PinocchioDynamics(hopper)
    sim = hp.simulate(dyn, hp.find_gait(hopper).best.apex, 2, record=True)
    frames = frames_from(sim, dyn, 30.0)
    with MeshcatServer() as server:
        scene = HopperScene(hopper, server.visualizer(), com_trace=sim.trajectory.y[:, :2])
        gait = write_html(scene, frames, 30.0, folder / "gait.html")
    with MeshcatServer() as server:
        scene = HopperScene(hopper, server.visualizer(), com_trace=sim.trajectory.y[:, :2])
        scene.vis["hopper"].delete()
        scene.vis[hp.viz.scene.ARROW_PATH].delete()
        empty = write_html(scene, frames, 30.0, folder / "empty.html")
    return gait, empty, len(frames.t), scene.paths


def _commands(html: str) -> list[dict]:
    blobs = re.findall(r"data:application/octet-binary;base64,([A-Za-z0-9+/=]+)", html)
    return [umsgpack.unpackb(base64.b64decode(b)) for b in blobs]


def test_offline_page_is_self_contained_and_holds_the_frames(utcs_html):
    gait, _, n_frames, paths = utcs_html
    html = gait.read_text()
    assert "MeshCat.Viewer" in html
    assert not re.search(r"(src|href)=[\"']https?://", html)  # nothing fetched from a network
    anims = [c for c in _commands(html) if c.get("type") == "set_animation"]
    assert len(anims) == 1
    clips = {a["path"]: a["clip"] for a in anims[0]["animations"]}
    trunk = next(v for k, v in clips.items() if k.endswith(paths[0]))
    position = next(t for t in trunk["tracks"] if t["name"] == ".position")
    assert len(position["keys"]) == n_frames
    xs = [k["value"][0] for k in position["keys"]]
    assert np.ptp(xs) > 0.01  # the hopper moves relative to the followed CoM: a real animation


def _screenshot(page: Path, out: Path) -> np.ndarray:
    subprocess.run(
        [
            CHROMIUM,
            *CHROMIUM_FLAGS,
            f"--user-data-dir={out.parent / ('profile-' + out.stem)}",
            "--window-size=800,600",
            "--virtual-time-budget=1500",
            f"--screenshot={out}",
            page.as_uri(),
        ],
        check=True,
        capture_output=True,
        timeout=120,
    )
    return mpimg.imread(out)[..., :3]


@pytest.mark.browser
@needs_browser
def test_offline_page_shows_the_hopper_in_chromium(utcs_html, tmp_path):
    assert CHROMIUM is not None, "HOPPER_REQUIRE_BROWSER is set but chromium is not installed"
    gait, empty, _, _ = utcs_html
    a = _screenshot(gait, tmp_path / "gait.png")
    b = _screenshot(empty, tmp_path / "empty.png")
    diff = np.abs(a - b).sum(axis=2) > 0.1
    h, w = diff.shape
    centre = diff[int(0.2 * h) : int(0.65 * h), int(0.35 * w) : int(0.65 * w)]
    assert centre.sum() > 500  # the trunk and leg drawn where the camera follows the CoM
    assert diff[: int(0.1 * h), : int(0.3 * w)].sum() == 0  # the sky is the same elsewhere
    assert b.std() > 0.01  # the empty scene renders too (ground, trace)


def _listening_inodes() -> dict[int, str]:
    """inode -> local address of LISTEN sockets (IPv4 and IPv6)."""
    out = {}
    for name in ("/proc/net/tcp", "/proc/net/tcp6"):
        for line in Path(name).read_text().splitlines()[1:]:
            parts = line.split()
            if parts[3] == "0A":
                out[int(parts[9])] = parts[1]
    return out


def _session_pids(sid: int) -> list[int]:
    pids = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[3]) == sid:
            pids.append(int(stat.parent.name))
    return pids


def _socket_inodes(pid: int) -> set[int]:
    inodes = set()
    for fd in Path(f"/proc/{pid}/fd").glob("*"):
        try:
            target = os.readlink(fd)
        except OSError:
            continue
        if target.startswith("socket:["):
            inodes.add(int(target[8:-1]))
    return inodes


@contextlib.contextmanager
def _hopper_view(*args):
    """hopper-view in a session of its own; yields the process and the URL it printed."""
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "hopper_pin.cli",
            "view",
            "--model",
            "utcs",
            "--cycles",
            "1",
            "--quiet",
            *args,
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )
    try:
        url = None
        deadline = time.monotonic() + 120
        while url is None and time.monotonic() < deadline:
            line = proc.stdout.readline()
            if not line:
                break
            m = re.search(r"open (http://\S+)", line)
            url = m.group(1) if m else None
        yield proc, url
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, 9)
            proc.wait()


@pytest.mark.server
def test_hopper_view_serves_on_loopback_only_and_leaves_no_process():
    with _hopper_view("--wait", "4", "--loops", "1") as (proc, url):
        assert url is not None and url.startswith("http://127.0.0.1:"), url
        listening = _listening_inodes()
        addresses = [
            listening[i] for pid in _session_pids(proc.pid) for i in _socket_inodes(pid) if i in listening
        ]
        assert len(addresses) >= 2  # the web server and the zmq socket
        for addr in addresses:
            host = addr.split(":")[0]
            assert host in ("0100007F", "00000000000000000000000001000000"), addr  # 127.0.0.1 / ::1
        assert proc.wait(timeout=120) == 0
        assert "Meshcat server stopped" in proc.stdout.read()
        time.sleep(0.5)
        assert _session_pids(proc.pid) == []


@pytest.mark.kill
def test_hopper_view_stops_its_server_on_ctrl_c():
    with _hopper_view("--wait", "60") as (proc, url):
        assert url is not None
        assert len(_session_pids(proc.pid)) >= 2  # hopper-view and its Meshcat server
        proc.send_signal(2)  # SIGINT to hopper-view alone, as Ctrl-C would
        assert proc.wait(timeout=30) == 130
        assert "interrupted" in proc.stderr.read()
        time.sleep(0.5)
        assert _session_pids(proc.pid) == []


@pytest.mark.kill
def test_the_meshcat_server_ends_when_hopper_view_is_killed():
    """SIGKILL cannot be caught: the server notices its parent is gone and ends by itself."""
    with _hopper_view("--wait", "60") as (proc, url):
        assert url is not None
        assert len(_session_pids(proc.pid)) >= 2
        os.kill(proc.pid, 9)
        proc.wait(timeout=10)
        deadline = time.monotonic() + 10
        while _session_pids(proc.pid) and time.monotonic() < deadline:
            time.sleep(0.1)
        assert _session_pids(proc.pid) == []
        assert time.monotonic() < deadline


def test_hopper_view_shows_a_saved_result(tmp_path, capsys):
    from hopper_pin.cli.command import find_gait_main, view_main

    result = tmp_path / "gait.json"
    assert (
        find_gait_main(["--model", "chls", "--set", "foot.radius=0.05", "--quiet", "--json", str(result)])
        == 0
    )
    assert view_main(["--result", str(result), "--cycles", "2", "--html", str(tmp_path / "r.html")]) == 0
    out = capsys.readouterr().out
    assert "chls: the periodic orbit, one period (0.5" in out and "shown 2 time(s)" in out
    assert (tmp_path / "r.html").stat().st_size > 100_000
    (tmp_path / "bad.json").write_text("{}")
    assert view_main(["--result", str(tmp_path / "bad.json")]) == 2


def test_stabilized_view_shows_the_run_over_the_ground_step(tmp_path):
    """``hopper view --stabilized`` writes the closed-loop run over a ground with a 5 cm step
    down: one ground piece per touchdown, the later ones 5 cm lower, and the hopper's frames."""
    from conftest import run_cli

    page = tmp_path / "stab.html"
    r = run_cli(
        "view", "--model", "chls", "--stabilized", "--hops", "14", "--step-down", "0.05", "--contact", "bilateral",
        "--preview", "--html", str(page),
    )  # fmt: skip
    assert r.returncode == 0, r.stderr
    assert "14 of 14 hops" in r.stdout
    commands = _commands(page.read_text())
    heights = {}
    for c in commands:
        if c.get("type") == "set_transform" and "/ground/" in c.get("path", ""):
            heights[int(c["path"].rsplit("/", 1)[1])] = float(
                np.asarray(c["matrix"]).reshape(4, 4, order="F")[2, 3]
            )
    assert len(heights) == 14
    assert all(abs(heights[i] + 0.01) < 1e-9 for i in range(10))  # the first ten at the level
    assert all(abs(heights[i] + 0.06) < 1e-9 for i in range(10, 14))  # then 5 cm down
    assert any(c.get("type") == "set_animation" for c in commands)
