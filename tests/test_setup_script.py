"""tools/setup.sh: a second run does nothing slow, and a failing step is named."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_a_second_setup_run_skips_every_step():
    result = subprocess.run(["bash", str(ROOT / "tools" / "setup.sh")], capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, result.stderr
    assert "setup:" not in result.stdout + result.stderr  # no step ran: all inputs unchanged


def test_a_failing_step_is_named_with_its_log(tmp_path):
    repo = tmp_path / "repo"
    (repo / "tools").mkdir(parents=True)
    shutil.copy(ROOT / "tools" / "setup.sh", repo / "tools" / "setup.sh")
    (repo / "requirements").mkdir()
    (repo / "requirements" / "ros-jazzy.txt").write_text("")
    (repo / "requirements" / "python.txt").write_text("trms-no-such-package-anywhere==0.0.1\n")
    (repo / "requirements" / "constraints.txt").write_text("")
    env = dict(os.environ, PYTHON=sys.executable)  # a venv's python makes a venv of its base interpreter
    result = subprocess.run(["bash", str(repo / "tools" / "setup.sh")], capture_output=True, text=True, timeout=600, env=env)
    assert result.returncode != 0
    assert "setup: FAILED at step 'dependencies'" in result.stderr
    assert str(repo / ".venv" / "setup-logs" / "dependencies.log") in result.stderr
