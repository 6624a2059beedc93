"""The compiled kernels' cache follows the files they compile in (trms_sim.fastpath.cache_depends_on).

Numba invalidates a cached function when its own file changes only. A kernel that compiles in a function of
another file is cached, that file is edited, and a new process calls the kernel again: without
``cache_depends_on`` it still returns the old result (the limitation this guards against, shown beside), with it
the new one.
"""

from __future__ import annotations

import subprocess
import sys
import textwrap
from pathlib import Path

KERNEL = """
import numba
from dep import bump
{guard}

@numba.njit(cache=True)
def kernel(x):
    return bump(x) * 10.0

{call}
"""


def _run(where: Path) -> list[str]:
    code = "import guarded, plain; print(guarded.kernel(1.0), plain.kernel(1.0))"
    out = subprocess.run([sys.executable, "-c", code], cwd=where, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    return out.stdout.split()


def test_an_edit_of_a_compiled_in_file_reaches_the_cached_kernel(tmp_path):
    dep = tmp_path / "dep.py"
    dep.write_text("import numba\n\n\n@numba.njit(inline='always')\ndef bump(x):\n    return x + 1.0\n")
    (tmp_path / "guarded.py").write_text(textwrap.dedent(KERNEL.format(
        guard="from trms_sim.fastpath import cache_depends_on",
        call="cache_depends_on([__file__.replace('guarded.py', 'dep.py')], kernel)")))
    (tmp_path / "plain.py").write_text(textwrap.dedent(KERNEL.format(guard="", call="")))
    assert _run(tmp_path) == ["20.0", "20.0"]
    assert any(tmp_path.glob("__pycache__/guarded.kernel-*.nbc")), "the kernel was not cached"
    dep.write_text(dep.read_text().replace("x + 1.0", "x + 2.0"))
    guarded, plain = _run(tmp_path)
    assert guarded == "30.0"  # recompiled with the edited function
    assert plain == "20.0"  # Numba alone keeps the stale machine code: the case cache_depends_on is for
    assert _run(tmp_path)[0] == "30.0"  # and the new machine code is cached again under the new digest
