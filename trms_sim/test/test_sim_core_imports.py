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


def _imports_of(path, package: str) -> set[str]:
    """The modules of ``package`` that the module at ``path`` imports anywhere (at the top or inside a function)."""
    import ast

    tree = ast.parse(path.read_text(encoding="utf-8"))
    here = path.stem if path.stem != "__init__" else ""
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            if node.level:  # relative: from . import x, from .x import y
                mods = [node.module] if node.module else [a.name for a in node.names]
                out.update(m.split(".")[0] for m in mods)
            elif node.module and node.module.startswith(package + "."):
                out.add(node.module.split(".")[1])
        elif isinstance(node, ast.Import):
            out.update(a.name.split(".")[1] for a in node.names if a.name.startswith(package + "."))
    return out - {here, ""}


def test_the_model_library_has_no_import_circle():
    """trms_sim's modules import each other in one direction only (the equations and the compiled kernels are
    leaves the model builds on), counting imports inside functions too: a circle dodged by a local import is
    still a circle."""
    from graphlib import CycleError, TopologicalSorter
    from pathlib import Path

    root = Path(__file__).resolve().parents[1] / "trms_sim"
    modules = {p.stem: p for p in root.glob("*.py") if p.stem != "__init__"}
    graph = {name: _imports_of(path, "trms_sim") & set(modules) for name, path in modules.items()}
    try:
        order = list(TopologicalSorter(graph).static_order())
    except CycleError as exc:
        raise AssertionError(f"import circle in trms_sim: {exc.args[1]}") from None
    assert order.index("equations") < order.index("fastpath") < order.index("effects") < order.index("model")


def test_the_nodes_do_not_load_numba_until_a_batch_runs():
    """A node process (the simulator, the bridge, a controller) runs no compiled batch: Numba, a fifth of a second of
    import, is loaded only where a batch or a backlash's play series needs it."""
    nodes = ["trms_sim.nodes.simulator", "trms_sim.nodes.bridge", "trms_control.nodes.controller", "trms_bringup.cli"]
    code = "import importlib, sys\n" + "".join(f"importlib.import_module({m!r})\n" for m in nodes)
    code += "assert 'numba' not in sys.modules, 'numba loaded'\n"
    code += "import numpy as np\nfrom trms_sim.effects import Backlash\n"
    code += "from trms_sim.params import default_params\nb = Backlash('main', 0.2)\nb.bind(default_params().as_dict(), 0.01)\n"
    code += "b.input_series(np.zeros((1, 5, 2)), np.arange(5) * 0.01)\nassert 'numba' in sys.modules\n"
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stdout + result.stderr
