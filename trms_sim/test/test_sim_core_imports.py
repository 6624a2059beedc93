"""The functional core imports no rclpy: it can be used (and tested) without ROS."""

from __future__ import annotations

import subprocess
import sys

CORE_MODULES = [
    "trms_sim", "trms_sim.model", "trms_sim.params", "trms_sim.effects", "trms_sim.integrate",
    "trms_sim.plant", "trms_sim.figures", "trms_sim.fastpath", "trms_sim.first_principles", "trms_sim.link_auth", "trms_sim.emulator",
    "trms_sim.rig_protocol", "trms_control", "trms_control.batch_loop", "trms_control.study", "trms_control.nonlinear_tuning",
    "trms_identification", "trms_bringup.graph",
]


def test_core_modules_do_not_load_rclpy():
    code = "import importlib, sys\n" + "".join(f"importlib.import_module({m!r})\n" for m in CORE_MODULES)
    code += "bad = [m for m in sys.modules if m.split('.')[0] in ('rclpy', 'trms_interfaces')]\nprint(bad)\nassert not bad, bad\n"
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stdout + result.stderr
