"""The compiled kernels of trms_sim.fastpath: their cache follows the files they compile in, and the rotors' filter
over a batch gives SciPy's values.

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


def test_lfilter_rows_is_scipys_filter_started_in_its_steady_state_bit_for_bit():
    """The rotors' exact states in the diagnosis come from one compiled call over every member of a batch; each row
    must be what ``scipy.signal.lfilter`` gives it alone, to the last bit (the diagnosis's findings depend on it)."""
    import numpy as np
    import pytest
    from scipy import signal

    from trms_sim.fastpath import lfilter_rows

    rng = np.random.default_rng(7)
    u = rng.normal(size=(5, 3000, 2)).cumsum(axis=1)
    for order in (1, 2):
        b = rng.uniform(-1.0, 1.0, (5, order + 1))
        b[:, 0] = 0.0 if order == 1 else b[:, 0]  # a ZOH numerator of a first-order lag has no direct term
        a = np.c_[np.ones(5), rng.uniform(-0.45, 0.45, (5, order))]
        gain = rng.uniform(0.5, 2.0, 5)
        out = np.full((5, 3000, 3), np.nan)
        lfilter_rows(b, a, u[:, :, 1], gain, out=out[:, :, order])  # a strided input and a strided output
        for p in range(5):
            x = u[p, :, 1]
            assert np.array_equal(out[p, :, order], gain[p] * x[:1] + signal.lfilter(b[p], a[p], x - x[:1]))
        assert np.isnan(out[:, :, 0]).all()  # nothing written beside the view
    with pytest.raises(ValueError, match="a\\[:, 0\\] == 1"):
        lfilter_rows(np.ones((5, 2)), np.full((5, 2), 2.0), u[:, :, 0], np.ones(5))


def test_the_kernels_term_torques_leave_out_zero_coefficients_without_changing_a_bit():
    """The compiled kernels evaluate a term function only where a coefficient of it is not zero; every torque must be
    the full sum's (every function times its coefficient), to the last bit, for sparse and dense rows and for the
    states of a diverging trial (huge, infinite, NaN), where 0 x inf poisons the full sum."""
    import math

    import numpy as np
    import pytest

    from trms_sim import fastpath

    if not fastpath.available():
        pytest.skip("numba is not installed")
    rng = np.random.default_rng(7)
    specials = [0.0, -0.0, 1e-300, 3e99, 1e101, 1e160, math.inf, -math.inf, math.nan]
    rows, same = 0, 0
    for trial in range(3000):
        x = rng.normal(0.0, 2.0, 7)
        if trial % 3 == 0:  # one or two states of a diverging trial
            for i in rng.choice(6, size=rng.integers(1, 3), replace=False):
                x[i] = specials[rng.integers(len(specials))] * (1 if rng.random() < 0.5 else -1)
        e = fastpath.NEUTRAL_ROW.copy()
        n_on = [1, 2, 3, 28][trial % 4]
        on = rng.choice(2 * fastpath.N_TERM_FUNCTIONS, size=n_on, replace=False)
        e[fastpath.TERM_COLUMN + on] = rng.normal(0.0, 0.1, n_on) * (rng.random(n_on) < 0.9)  # some exact zeros too
        state = tuple(float(v) for v in x)
        fast = fastpath._term_torques(state, e)
        full = fastpath._all_term_torques(state, e)
        rows += 1
        same += all((a == b and math.copysign(1.0, a) == math.copysign(1.0, b)) or (math.isnan(a) and math.isnan(b))
                    for a, b in zip(fast, full))
    assert same == rows, f"{rows - same} of {rows} torques differ"


def test_the_kernels_sign_is_the_equations_sign_on_every_kind_of_float():
    import math

    from trms_sim import fastpath
    from trms_sim.equations import sign_scalar

    values = [0.0, -0.0, 1e-320, -1e-320, 2.5, -2.5, 1e308, -1e308, math.inf, -math.inf, math.nan]
    for v in values:
        a, b = fastpath._sgn(v), sign_scalar(v)
        assert a == b and math.copysign(1.0, a) == math.copysign(1.0, b), (v, a, b)
