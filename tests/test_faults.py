"""Faults injected into running loops (real processes, DDS, UDP): the loop survives and the figures are counted."""

from __future__ import annotations

import pytest

from trms_bringup.studies.faults import controller_killed, link_fault

pytestmark = pytest.mark.ros


def test_the_pitch_loop_holds_through_a_lossy_link_and_counts_the_loss(tmp_path, domain_id):
    r = link_fault(tmp_path / "loss", "link: loss", ["--drop", "0.2", "--seed", "2"], duration_s=10.0, domain_id=domain_id)
    assert r["rms_error_rad"] < 0.02  # still at its set-point
    assert 0.1 * r["measurements"] < r["lost_measurements"] < 0.4 * r["measurements"]  # about a fifth, counted from the sequence


def test_a_killed_controller_leaves_the_rotor_at_0_volt_within_the_command_timeout(tmp_path, domain_id):
    r = controller_killed(tmp_path / "controller", at_s=2.0, domain_id=domain_id)
    # command_timeout_s = 0.5 s; the time is the simulator's own stamp of its first 0 V state, taken against the
    # kill on this host's system clock (the client's arrival time, which a loaded machine stretches, is reported beside)
    assert r["simulator_kept_running"] and 0.4 <= r["time_to_0V_s"] <= 1.25, r
    assert r["seen_by_client_after_s"] >= r["time_to_0V_s"] - 0.05, r


def test_a_link_too_slow_for_the_loop_is_caught(tmp_path, domain_id):
    """The gateway measures the loop delay on its own clock; the controller knows its loop's delay margin (75 ms for
    this FOPID): 50 ms each way is past it (a warning, the oscillation the fault table shows), 150 ms each way past
    the 250 ms limit (the rotor rests); a plain link is neither."""
    fine = link_fault(tmp_path / "none", "link: none", [], duration_s=6.0, domain_id=domain_id)
    assert fine["loop_delay_median_s"] < 0.02 and fine["warned_after_s"] is None and fine["rested_after_s"] is None, fine
    assert 0.05 < fine["delay_margin_s"] < 0.1, fine
    slow = link_fault(tmp_path / "slow", "link: delay", ["--delay-ms", "50", "--jitter-ms", "5", "--seed", "1"], duration_s=6.0,
                      domain_id=domain_id)
    assert 0.08 < slow["loop_delay_median_s"] < 0.15, slow  # both ways, and the loop's own sample
    assert slow["warned_after_s"] is not None and slow["warned_after_s"] < 2.0 and slow["rested_after_s"] is None, slow
    slower = link_fault(tmp_path / "slower", "link: delay", ["--delay-ms", "150", "--jitter-ms", "5", "--seed", "1"], duration_s=6.0,
                        domain_id=domain_id)
    assert slower["rested_after_s"] is not None and slower["rested_after_s"] < 3.0, slower
