"""Session-wide test set-up: the order of the CPU-bound session and the diagnosis suites' confusion tables.

Order: ``make test`` runs the CPU-bound tests on two workers with work stealing (``--dist worksteal``); each
worker starts on its half of the collection and an idle one takes tests from the end of the other's queue, so
the costliest tests go first and the short ones fill in at the end (longest processing time first). A test's
cost is what its ``cost`` marker says it does (a suite case: its record's length times its parameter groups
and one), not a measured time.

Tables: every case of a hidden-cause suite records what it named (``record_property("hidden_suite", ...)``,
carried back from the workers); at the end of the session each suite's confusion table is printed.
"""

from __future__ import annotations

import os
from collections import defaultdict

# One BLAS thread per process: the workers (and the nodes the graph tests start) are already one per core, and
# the diagnosis's many small least-squares problems gain nothing from a second OpenBLAS thread, which only
# spins: on this two-core machine a diagnosis spent twice its CPU time and, beside a busy core, ran 2.6 times
# slower (docs/performance.md). Set before any test module imports numpy; a value set outside is kept.
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")


def pytest_collection_modifyitems(items) -> None:
    """The tests with a ``cost`` marker first, costliest first; every other test after them, in collection order."""
    def cost(item) -> float:
        m = item.get_closest_marker("cost")
        return float(m.args[0]) if m else 0.0

    items.sort(key=lambda item: -cost(item))  # stable: the rest keep their order


def pytest_terminal_summary(terminalreporter) -> None:
    """The confusion table of every suite whose cases ran in this session."""
    cases = defaultdict(list)
    for key in ("passed", "failed", "xfailed", "xpassed"):
        for report in terminalreporter.stats.get(key, []):
            if getattr(report, "when", "call") != "call":
                continue
            for name, value in getattr(report, "user_properties", []):
                if name in ("hidden_suite", "truth_plant", "term_suite"):
                    cases[(name, value["suite"])].append(value)
    if not cases:
        return
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).parent / "trms_identification" / "test"))
    from hidden_suite import confusion_table

    terminalreporter.section("diagnosis suites: confusion tables (rows: hidden, columns: named)")
    for (kind, suite), values in sorted(cases.items()):
        ok = sum(v["ok"] for v in values)
        terminalreporter.write_line(f"{kind} {suite}: {ok} of {len(values)} cases right")
        rows = [tuple(r) for v in values for r in v["rows"]]
        for line in confusion_table(rows).splitlines():
            terminalreporter.write_line("  " + line)
