"""trms launch, trms param, trms topic and trms bag as a user runs them: real processes over real DDS.

Each test gives the commands the caller's environment (a ROS domain of the test's own, discovery on
localhost), exactly as two shells of one user would share it. Bags are read back with rosbags.
"""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from trms_bringup.cli.bringup import RUN_MARKER
from trms_bringup.graph import PARAMS_DIR, params_in_file
from trms_identification.bag import read_topics

pytestmark = pytest.mark.ros
BIN = Path(sys.executable).parent
KP0 = params_in_file(PARAMS_DIR / "pitch_controller.yaml", "trms_pitch_controller")["kp"]  # the sim configuration's pitch gain


def _env(domain_id: int) -> dict[str, str]:
    return dict(os.environ, ROS_DOMAIN_ID=str(domain_id), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", PYTHONUNBUFFERED="1")


def _cli(verb: str, *args: str, env: dict[str, str], timeout: float = 60.0) -> subprocess.CompletedProcess:
    return subprocess.run([str(BIN / "trms"), verb, *args], env=env, capture_output=True, text=True, timeout=timeout)


def _start_bringup(args: list[str], env: dict[str, str], cwd: Path) -> tuple[subprocess.Popen, Path]:
    out = cwd / "bringup.out"
    proc = subprocess.Popen([str(BIN / "trms"), "launch", *args], env=env, cwd=cwd, stdout=out.open("w"), stderr=subprocess.STDOUT)
    return proc, out


def _wait_for(out: Path, text: str, proc: subprocess.Popen, timeout: float = 90.0) -> None:
    deadline = time.monotonic() + timeout
    while text not in out.read_text():
        if proc.poll() is not None:
            pytest.fail(f"trms launch exited ({proc.returncode}) before printing {text!r}:\n{out.read_text()[-3000:]}")
        if time.monotonic() > deadline:
            pytest.fail(f"trms launch did not print {text!r} within {timeout:g} s:\n{out.read_text()[-3000:]}")
        time.sleep(0.1)


def _graph_processes(log_dir: Path) -> list[str]:
    """Live processes started by the bring-up whose logs are in ``log_dir`` (each carries it in its environment)."""
    marker = f"{RUN_MARKER}={Path(log_dir).resolve()}".encode()
    found = []
    for proc in Path("/proc").glob("[0-9]*"):
        try:
            if marker in (proc / "environ").read_bytes().split(b"\0") and (proc / "stat").read_text().split()[2] != "Z":
                found.append((proc / "cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace"))
        except OSError:  # gone meanwhile, or not ours
            continue
    return found


def _stop(proc: subprocess.Popen) -> None:
    """End a bring-up that a failing test left running: SIGTERM (its ordered stop), SIGKILL if it hangs."""
    if proc.poll() is None:
        proc.terminate()
        try:
            proc.wait(timeout=30)
        except subprocess.TimeoutExpired:
            proc.kill()


def test_live_gain_change_shows_in_the_recorded_bag(tmp_path, domain_id):
    """The issue's 'done when': bring-up with a recording, a gain changed from another shell, the bag shows it."""
    env = _env(domain_id)
    # no --duration: a busy machine may take longer than any fixed run for the commands below; Ctrl-C ends it, as a user does
    proc, out = _start_bringup(["sim", "--record", "run1"], env, tmp_path)
    try:
        _wait_for(out, "[trms launch] up:", proc)
        deadline = time.monotonic() + 30.0
        while True:  # until the pitch step (2 s after the set-point generator's first state) reached the controller
            echo = _cli("topic", "echo", "/trms/controller/pitch/status", "--once", env=env)
            if "setpoint: 0.2" in echo.stdout:
                break
            assert time.monotonic() < deadline, f"no pitch step in the controller's status:\n{echo.stdout}{echo.stderr}"
        time.sleep(1.0)
        assert f"Double value is: {KP0}" in _cli("param", "get", "/trms_pitch_controller", "kp", env=env).stdout
        before = time.time()
        res = _cli("param", "set", "/trms_pitch_controller", "kp", "2.0", env=env)
        after = time.time()
        assert res.returncode == 0 and "Set parameter successful" in res.stdout, res.stderr
        assert "Double value is: 2.0" in _cli("param", "get", "/trms_pitch_controller", "kp", env=env).stdout
        # refusals while it runs: the node's reason, a wrong type before sending, an unknown name with the list
        bad = _cli("param", "set", "/trms_pitch_controller", "lambda", "3.0", env=env)
        assert bad.returncode == 1 and "lambda must lie in (0, 2]" in bad.stderr
        wrong = _cli("param", "set", "/trms_pitch_controller", "kp", "fast", env=env)
        assert wrong.returncode == 2 and "is double" in wrong.stderr
        unknown = _cli("param", "get", "/trms_pitch_controller", "kq", env=env)
        assert unknown.returncode == 1 and "its parameters are" in unknown.stderr and "kp" in unknown.stderr
        wanted = {"/trms/state", "/trms/rotor_voltage", "/trms/controller/pitch/status"}
        for _attempt in range(3):  # (as a user runs it again when a busy machine's discovery was still under way)
            topics = _cli("topic", "list", env=env).stdout.split()
            if wanted <= set(topics):
                break
        assert wanted <= set(topics), topics
        assert "p_term:" in echo.stdout and echo.stdout.rstrip().endswith("---")  # (the echo above)
        hz = _cli("topic", "hz", "/trms/state", "--duration", "5", env=env)  # (its last line: the last 100 arrivals)
        assert "average rate:" in hz.stdout, hz.stdout + hz.stderr
        rate = float(hz.stdout.split("average rate:")[-1].split()[0])
        assert 80.0 < rate < 120.0, hz.stdout  # the real-time simulator's 100 Hz
        proc.send_signal(signal.SIGINT)
        assert proc.wait(timeout=60) == 0, out.read_text()[-3000:]
    finally:
        _stop(proc)
    log = out.read_text()
    assert "rotors set to 0 V" in log  # the ordered stop
    assert "[trms_pitch_controller] [INFO]" in log and f"changed (bumpless): kp {KP0!r} -> 2.0" in log  # prefixed node logs
    info = _cli("bag", "info", str(tmp_path / "run1"), env=env)
    assert info.returncode == 0
    for topic in ("/trms/state", "/trms/rotor_voltage", "/trms/controller/pitch/status", "/trms/setpoint/pitch"):
        assert f"Topic: {topic} |" in info.stdout
    st = read_topics(tmp_path / "run1", ["/trms/controller/pitch/status"])["/trms/controller/pitch/status"]
    t, p, e = st["t"], st["p_term"], st["error"]
    live = np.abs(e) > 1e-3
    ratio = p[live] / e[live]
    assert np.allclose(ratio[t[live] < before], KP0, rtol=1e-6) and (t[live] < before).sum() > 20
    assert np.allclose(ratio[t[live] > after + 0.05], 2.0, rtol=1e-6) and (t[live] > after + 0.05).sum() > 20
    assert not _graph_processes(tmp_path / "run1-logs")


def test_a_node_that_dies_takes_the_graph_down_and_names_it(tmp_path, domain_id):
    env = _env(domain_id)
    proc, out = _start_bringup(["sim", "--set", "trms_yaw_controller.mode=quantum", "--logs", str(tmp_path / "logs")], env, tmp_path)
    code = proc.wait(timeout=90)
    text = out.read_text()
    assert code == 1 and "/trms_yaw_controller exited with status 1" in text and "quantum" in text
    assert not _graph_processes(tmp_path / "logs")


def test_sigterm_stops_everything_and_keeps_the_bag(tmp_path, domain_id):
    env = _env(domain_id)
    proc, out = _start_bringup(["sim_lockstep", "--record", "bag", "--processes"], env, tmp_path)
    try:
        _wait_for(out, "[trms launch] up:", proc)
        assert len(_graph_processes(tmp_path / "bag-logs")) == 5  # the check sees them while they run: one process per node
        time.sleep(1.0)
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(timeout=60) == 0, out.read_text()[-3000:]
    finally:
        _stop(proc)
    assert "stopping (SIGTERM)" in out.read_text()
    st = read_topics(tmp_path / "bag", ["/trms/state"])["/trms/state"]
    assert st["t"].size > 10 and st["t"][0] == 0.0  # the lock-step bag starts with the run
    assert not _graph_processes(tmp_path / "bag-logs")


def test_no_node_outlives_a_killed_bringup(tmp_path, domain_id):
    proc, out = _start_bringup(["sim", "--logs", str(tmp_path / "logs")], _env(domain_id), tmp_path)
    try:
        _wait_for(out, "[trms launch] up:", proc)
        assert len(_graph_processes(tmp_path / "logs")) == 4
        proc.kill()  # SIGKILL: no ordered stop; the children get SIGTERM from the kernel
        proc.wait(timeout=10)
        deadline = time.monotonic() + 15
        while _graph_processes(tmp_path / "logs") and time.monotonic() < deadline:
            time.sleep(0.2)
        assert not _graph_processes(tmp_path / "logs")
    finally:
        _stop(proc)


def test_hil_runs_the_bridge_against_the_emulator_over_the_authenticated_link(tmp_path, domain_id):
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    from trms_sim.link_auth import private_key_file

    key = private_key_file(tmp_path / "rig.key")  # one key for both ends of the link, from one --set
    env = _env(domain_id)
    proc, out = _start_bringup(["hil", "--duration", "4", "--set", f"trms_bridge.rig_port={port}", "--set", f"trms_bridge.key_file={key}",
                                "--record", "hil"], env, tmp_path)
    assert proc.wait(timeout=90) == 0, out.read_text()[-3000:]
    text = out.read_text()
    assert f"listening on 127.0.0.1:{port} (authenticated with the key in {key})" in text and "bridge stopped" in text
    assert "dropped {'unauthenticated': 0, 'replayed': 0, 'stale': 0}" in text
    st = read_topics(tmp_path / "hil", ["/trms/state"])["/trms/state"]
    assert st["t"].size > 100  # the emulator's measurements reached the bag through the bridge


@pytest.mark.parametrize(("args", "message"), [
    (["simx"], "one of sim, sim_lockstep"),
    (["sim", "--set", "trms_nobody.kp=1"], "its nodes are"),
    (["sim", "--set", "trms_pitch_controller.kp=fast"], "is double"),
    (["replay"], "needs trms_player.bag_path"),
])
def test_bad_input_is_refused_before_anything_starts(tmp_path, domain_id, args, message):
    res = _cli("launch", *args, env=_env(domain_id))
    assert res.returncode == 2 and message in res.stderr


def test_an_existing_bag_folder_is_refused_unless_overwrite(tmp_path, domain_id):
    (tmp_path / "run1").mkdir()
    (tmp_path / "run1" / "keep.txt").write_text("mine")
    res = subprocess.run([str(BIN / "trms"), "launch", "sim", "--record", "run1", "--duration", "1"], env=_env(domain_id), cwd=tmp_path,
                         capture_output=True, text=True, timeout=60)
    assert res.returncode == 2 and "--overwrite" in res.stderr
    assert (tmp_path / "run1" / "keep.txt").read_text() == "mine"
    rec = _cli("bag", "record", str(tmp_path / "run1"), "--duration", "1", env=_env(domain_id))
    assert rec.returncode == 2 and "--overwrite" in rec.stderr


def test_param_reports_a_node_that_is_not_running(domain_id):
    res = _cli("param", "--timeout", "1", "get", "/trms_pitch_controller", "kp", env=_env(domain_id))
    assert res.returncode == 1 and "is not running" in res.stderr
