#!/usr/bin/env bash
# `make test`'s pytest: two sessions side by side on this machine's cores.
#  - first priority: the tests that depend on wall-clock time (real DDS graphs at 100 Hz, sockets with short
#    timeouts; markers `ros` and `wallclock`), one at a time (two graphs of six 100 Hz processes on two cores
#    delay each other's timers), at normal priority, output live;
#  - beside them at nice 19: the CPU-bound suites (identification, diagnosis, tuning), which take whatever
#    the first session leaves idle; their output follows when both have ended (live in .test-logs/cpu.log).
# A busy core then delays a CPU-bound suite, never a 100 Hz graph's timer. Extra arguments go to both sessions.
set -uo pipefail
cd "$(dirname "$0")/.."
PY=.venv/bin/python
WORKERS="${PYTEST_WORKERS:-2}"
mkdir -p .test-logs
# the project's own bytecode (tools/setup.sh compiles the environment's): the tests start a few hundred processes
"$PY" -m compileall -q trms_sim trms_control trms_identification trms_bringup tests >/dev/null || true
LOG=.test-logs/cpu.log

nice -n 19 "$PY" -m pytest -n "$WORKERS" --dist worksteal -p no:cacheprovider --durations=12 -m "not ros and not wallclock" "$@" >"$LOG" 2>&1 &
CPU=$!
trap 'kill -- "$CPU" 2>/dev/null; exit 130' INT TERM
echo "[make test] CPU-bound suites running beside at nice 19 (pid $CPU, output in $LOG, printed at the end)"
echo "[make test] wall-clock tests (DDS graphs, sockets):"
"$PY" -m pytest -n 1 -m "ros or wallclock" "$@"
RT=$?
RERUN=""
if [ "$RT" -eq 1 ]; then
    # a 100 Hz graph on a shared two-core machine meets stalls of 0.1-0.3 s (the bridge's measured loop delay):
    # the tests that failed run once more; a failure that is the code's fails again and counts
    echo "[make test] wall-clock tests that failed, once more (the first failures are printed above):"
    "$PY" -m pytest -n 1 -m "ros or wallclock" --last-failed "$@"
    RT=$?
    RERUN=" (after one rerun of its failures)"
fi
wait "$CPU"
CPU_RC=$?
echo
echo "[make test] CPU-bound suites (ran beside, at nice 19):"
cat "$LOG"
# pytest's exit code 5 (nothing collected) counts as a pass for a session that a -k or path argument emptied
ok() { [ "$1" -eq 0 ] || [ "$1" -eq 5 ]; }
if ok "$RT" && ok "$CPU_RC" && ! { [ "$RT" -eq 5 ] && [ "$CPU_RC" -eq 5 ]; }; then
    echo "[make test] both sessions passed$RERUN"
    exit 0
fi
echo "[make test] FAILED: wall-clock session exit $RT$RERUN, CPU-bound session exit $CPU_RC"
exit 1
