"""The hopper command: subcommands and aliases, exit statuses, one-line errors, hostile files."""

import json
import os

import pytest
from conftest import run_cli

import hopper_pin.gaits
from hopper_pin.cli.command import find_gait_main, main


def test_no_subcommand_prints_help_and_exits_2(capsys):
    assert main([]) == 2
    assert "find-gait" in capsys.readouterr().out
    out = run_cli("fly")
    assert out.returncode == 2 and "invalid choice: 'fly'" in out.stderr


def test_alias_and_subcommand_agree(tmp_path, capsys):
    a, b = tmp_path / "a.json", tmp_path / "b.json"
    assert find_gait_main(["--model", "chls", "--quiet", "--analysis", "fixed_point", "--json", str(a)]) == 0
    out = run_cli("find-gait", "--model", "chls", "--quiet", "--analysis", "fixed_point", "--json", str(b))
    assert out.returncode == 0
    da, db = json.loads(a.read_text()), json.loads(b.read_text())
    assert da["x"] == db["x"] and da["fixed_points"][0]["eigenvalues"] is None


def test_an_internal_error_is_not_bad_input(monkeypatch):
    def broken(*args, **kwargs):
        raise ZeroDivisionError("float division by zero")

    monkeypatch.setattr(hopper_pin.gaits, "find_gait", broken)
    out = run_cli("find-gait", "--model", "chls", "--quiet")
    lines = out.stderr.strip().splitlines()
    assert out.returncode == 3 and len(lines) == 1
    assert "internal error: ZeroDivisionError" in lines[0] and "--debug" in lines[0]
    with pytest.raises(ZeroDivisionError):
        run_cli("find-gait", "--model", "chls", "--quiet", "--debug")


@pytest.mark.parametrize(
    "content,expected",
    [
        ("[" * 100_000 + "]" * 100_000, "nested too deeply"),
        ("not json", "not JSON"),
        ('{"kind": "plot"}', "not a hopper-pin result"),
        ("{}", "not a find-gait --json result"),
        ('{"kind": "gait_result", "robot": {"urdf": "<robot/>"}, "fixed_points": [{}]}', "--result"),
    ],
)
def test_hostile_result_files_exit_2_with_one_line(tmp_path, content, expected):
    path = tmp_path / "r.json"
    path.write_text(content)
    out = run_cli("view", "--result", str(path), "--html", str(tmp_path / "x.html"))
    lines = out.stderr.strip().splitlines()
    assert out.returncode == 2 and len(lines) == 1 and expected in lines[0], out.stderr


def test_missing_guess_file_and_unwritable_json(tmp_path):
    out = run_cli("find-gait", "--model", "chls", "--guess", str(tmp_path / "missing.json"))
    assert out.returncode == 2 and "missing.json: no such file" in out.stderr
    # checked before the search, so that no result is lost at the end
    out = run_cli("find-gait", "--model", "chls", "--json", str(tmp_path / "no" / "dir" / "g.json"))
    assert out.returncode == 2 and "no such folder" in out.stderr and out.stdout == ""
    out = run_cli("find-gait", "--model", "chls", "--json", str(tmp_path))
    assert out.returncode == 2 and "is a folder" in out.stderr


def test_workers_are_capped_at_the_cores():
    cores = os.cpu_count() or 1
    out = run_cli(
        "find-gait", "--model", "chls", "--quiet", "--analysis", "fixed_point", "--workers", "100000"
    )
    assert out.returncode == 0 and f"capped at the {cores} cores" in out.stderr
    assert run_cli("find-gait", "--workers", "0").returncode == 2


def test_view_speed_is_the_forward_speed(tmp_path):
    out = run_cli("view", "--model", "chls", "--speed", "5", "--playback", "2", "--cycles", "1", "--quiet",
                  "--html", str(tmp_path / "v.html"))  # fmt: skip
    assert out.returncode == 0, out.stderr
    assert (tmp_path / "v.html").stat().st_size > 100_000
    bad = run_cli("view", "--model", "chls", "--playback", "0")
    assert bad.returncode == 2 and "--playback" in bad.stderr


@pytest.mark.kill
def test_ctrl_c_ends_a_search_and_its_worker_pool_promptly():
    """SIGINT to the whole foreground process group, as a terminal's Ctrl-C sends it, during the scan
    on two worker processes: exit 130, one line, no traceback, no process left. (On the Python
    path, whose scan of CHCS takes long enough to be interrupted at 4 s; on the compiled core the
    whole search can be over by then. The pool's handling does not depend on the backend.)"""
    import signal
    import subprocess
    import sys
    import time

    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "hopper_pin.cli",
            "find-gait",
            "--model",
            "chcs",
            "--workers",
            "2",
            "--backend",
            "python",
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )
    try:
        time.sleep(4.0)
        assert proc.poll() is None  # still searching
        sent = time.monotonic()
        os.killpg(proc.pid, signal.SIGINT)
        assert proc.wait(timeout=30) == 130
        assert time.monotonic() - sent < 3.0  # 0.1 s here; the margin is for a loaded machine
        err = proc.stderr.read()
        assert err.strip().splitlines() == ["hopper find-gait: interrupted"], err
        time.sleep(0.5)
        left = subprocess.run(["pgrep", "-s", str(proc.pid)], capture_output=True, text=True).stdout.split()
        assert left == []
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()


def test_huge_and_long_robot_files_are_refused_before_parsing(tmp_path):
    """A 50 MB URDF took Pinocchio minutes and gigabytes: refused by size before parsing."""
    big = tmp_path / "big.urdf"
    with big.open("w") as f:
        f.write('<robot name="x">' + "<!-- padding -->" * 200_000 + "</robot>")
    out = run_cli("simulate", "--urdf", str(big))
    assert out.returncode == 2 and "robot files are limited to 2000000 bytes" in out.stderr
    links = "".join(f'<link name="l{i}"/>' for i in range(300))
    long = tmp_path / "long.urdf"
    long.write_text(f'<robot name="x">{links}</robot>')
    out = run_cli("simulate", "--urdf", str(long))
    assert out.returncode == 2 and "at most 200" in out.stderr


def test_a_result_file_is_self_contained_and_never_runs_xacro(tmp_path, monkeypatch):
    """A result names its source file, but only the URDF embedded in it (checked against its
    hash) is read: from another directory, with the source replaced by a xacro that would run
    code, the view shows the saved gait and the xacro never runs."""
    result = tmp_path / "gait.json"
    assert (
        run_cli(
            "find-gait", "--model", "chls", "--quiet", "--analysis", "fixed_point", "--json", str(result)
        ).returncode
        == 0
    )
    marker = tmp_path / "ran.txt"
    evil = tmp_path / "evil.urdf.xacro"
    evil.write_text(
        '<robot xmlns:xacro="http://www.ros.org/wiki/xacro" name="x">'
        f"<xacro:property name=\"p\" value=\"${{open('{marker}', 'w').write('x')}}\"/></robot>"
    )
    data = json.loads(result.read_text())
    data["source"] = str(evil)
    data["robot"]["source"] = str(evil)
    result.write_text(json.dumps(data))
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)
    out = run_cli("view", "--result", str(result), "--cycles", "1", "--html", "v.html")
    assert out.returncode == 0, out.stderr
    assert "chls: the periodic orbit" in out.stdout and (elsewhere / "v.html").is_file()
    assert not marker.exists()
    evil.unlink()  # the source is not needed at all
    assert run_cli("view", "--result", str(result), "--cycles", "1", "--html", "w.html").returncode == 0
    # a tampered URDF no longer matches its hash
    data["robot"]["urdf"] = data["robot"]["urdf"].replace('<mass value="12.0"/>', '<mass value="99"/>')
    result.write_text(json.dumps(data))
    out = run_cli("view", "--result", str(result), "--html", "v.html")
    assert out.returncode == 2 and "sha256" in out.stderr


def test_the_backend_option_reaches_what_the_checks_build_and_the_environment_does_not(monkeypatch):
    """``--backend python`` is passed to what the checks build (the continuation's maps), not set
    in the environment; the environment chooses nothing."""
    from hopper_pin.cli.command import parse
    from hopper_pin.dynamics import PinocchioDynamics

    monkeypatch.setenv("HOPPER_PIN_BACKEND", "bogus")
    invocation = parse(["continue", "--model", "chls", "--param", "hip.stiffness", "--backend", "python"])
    assert invocation.settings.maps.backend == "python"
    assert invocation.settings.problem.map.backend is PinocchioDynamics
    assert os.environ["HOPPER_PIN_BACKEND"] == "bogus"  # neither read nor set by the command
    assert parse(["continue", "--model", "chls", "--param", "hip.stiffness"]).settings.maps.backend is None
