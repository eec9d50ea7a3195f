"""Real-time settings (haptics.loop.realtime) and the pacer's calibrated spin (haptics.loop.pacing):
applied for real on this machine, refused for real in a process without the privilege."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from estimation.errors import ConfigError
from haptics.loop.pacing import Pacer, calibrate_wakeup, timing_summary
from haptics.loop.realtime import RealtimeParams, RealtimeSession, rt_throttling


def _may_use_fifo() -> bool:
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(1))
    except PermissionError:
        return False
    os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
    return True


def test_params_name_the_bad_field():
    with pytest.raises(ConfigError, match=r"rt_priority = 100: expected an integer from 0"):
        RealtimeParams(priority=100)
    with pytest.raises(ConfigError, match=r"cpu = 4096: expected one of the CPUs"):
        RealtimeParams(cpu=4096)
    assert not RealtimeParams().any and RealtimeParams(lock_memory=True).any


@pytest.mark.skipif(not _may_use_fifo(), reason="this process may not use SCHED_FIFO")
def test_session_applies_the_settings_and_restores_the_process_own():
    cpu = min(os.sched_getaffinity(0))
    before = (os.sched_getscheduler(0), os.sched_getaffinity(0))
    with RealtimeSession(RealtimeParams(priority=5, cpu=cpu, lock_memory=True)) as rt:
        assert os.sched_getscheduler(0) == os.SCHED_FIFO and os.sched_getparam(0).sched_priority == 5
        assert os.sched_getaffinity(0) == {cpu}
        with open("/proc/self/status") as status:
            locked_kb = next(int(line.split()[1]) for line in status if line.startswith("VmLck:"))
        assert locked_kb > 1000  # the interpreter's pages, faulted in and locked
        report = rt.report(duty=0.99)
    assert report["applied"] == {"rt_priority": 5, "cpu": cpu, "lock_memory": True} and report["refused"] == {}
    if rt_throttling() is not None:
        # a loop that keeps the CPU 99 % of each period runs into the kernel's throttling
        assert any("throttling" in w for w in report["warnings"])
    assert (os.sched_getscheduler(0), os.sched_getaffinity(0)) == before


_UNPRIVILEGED = textwrap.dedent("""
    import json, os
    from estimation.errors import ConfigError
    from haptics.loop.realtime import RealtimeParams, RealtimeSession
    # imported first: the unprivileged user may not read the interpreter's files
    os.setgroups([]); os.setgid(65534); os.setuid(65534)
    try:
        with RealtimeSession(RealtimeParams(priority=10)):
            pass
    except ConfigError as error:
        print(error)
    with RealtimeSession(RealtimeParams(priority=10, lock_memory=True, best_effort=True)) as rt:
        print(json.dumps(rt.report()["refused"]))
        print(os.sched_getscheduler(0))
""")


@pytest.mark.skipif(os.geteuid() != 0, reason="dropping to an unprivileged user needs root")
def test_without_the_privilege_the_run_is_refused_in_one_line_or_run_best_effort():
    proc = subprocess.run([sys.executable, "-c", _UNPRIVILEGED], capture_output=True, text=True, timeout=60,
                          cwd="/")
    assert proc.returncode == 0, proc.stderr
    refusal, refused, policy = proc.stdout.splitlines()
    assert refusal.startswith("rt_priority = 10: expected the privilege to run SCHED_FIFO")
    assert refusal.endswith("--rt-best-effort runs without it")
    # best effort: both refused (nobody's RLIMIT_RTPRIO is 0, its RLIMIT_MEMLOCK below the
    # interpreter's size), the run goes on under the normal policy
    assert set(__import__("json").loads(refused)) == {"rt_priority", "lock_memory"}
    assert int(policy) == os.SCHED_OTHER


def test_calibrated_spin_is_the_wakeup_latency_within_one_period():
    cal = calibrate_wakeup(500_000, sleeps=50)
    assert 0 <= cal.p99_late_ns <= cal.max_late_ns
    assert cal.spin_ns == min(500_000, cal.p99_late_ns + 10_000)


def test_period_statistics_count_long_periods_and_fill_the_histogram():
    pacer = Pacer(1_000_000, 6, realtime=False)
    pacer.exec_ns[:] = [100_000] * 6
    # periods of 1.0, 1.6, 2.5, 1.0 and 4.0 ms (the first tick has none)
    pacer.period_actual_ns[:] = [0, 1_000_000, 1_600_000, 2_500_000, 1_000_000, 4_000_000]
    pacer.realtime = True
    t = timing_summary(pacer, 6)
    assert t["longest_period_us"] == 4000.0
    assert (t["periods_over_1_5x"], t["periods_over_2x"]) == (3, 2)
    counts = np.array(t["period_histogram"]["counts"])
    assert counts.size == 61 and counts.sum() == 5
    assert counts[20] == 2 and counts[32] == 1 and counts[50] == 1 and counts[60] == 1  # 4 ms: the overflow bin
    # errors 0, 0.6, 1.5, 0, 3 ms: the 99th percentile interpolates 96 % of the way from 1.5 to 3 ms
    assert t["period_error_p99_us"] == pytest.approx(2940.0, abs=1e-6)


def _wall_loop(rate_hz: float):
    import dataclasses

    from haptics.device.config import SimulationParams
    from haptics.loop.params import LoopParams
    from haptics.scenarios.catalog import scenario

    sc = scenario("wall")
    tick = 1.0 / rate_hz
    config = dataclasses.replace(sc.device, simulation=SimulationParams(tick_s=tick, physics_step_s=tick / 10))
    return sc.loop(LoopParams(shadows=()), config=config)


def test_a_rate_the_tick_does_not_fit_is_reported_before_the_run():
    from haptics.loop.realtime import calibrate_rate

    slow = calibrate_rate(_wall_loop(1000.0))
    # a tick of the wall without shadows takes about 0.1 ms: 1 kHz holds on an idle machine, but a
    # loaded one can preempt the calibration's ticks past 1 ms, so only the verdict's consistency
    # is asserted here
    assert slow.period_us == 1000.0 and slow.tick_mean_us > 0
    assert slow.holds == (slow.tick_mean_us + slow.spin_margin_us <= 1000.0 and slow.per_tick_us <= 1000.0)
    assert slow.per_tick_us > 0
    assert slow.describe().startswith("1000 Hz can be held" if slow.holds else "1000 Hz cannot be held")
    # a margin of the whole period is a machine whose sleeps woke a period late: said so
    assert ("a period or more" in slow.describe()) == (slow.spin_margin_us >= 1000.0)
    assert (slow.spin_margin_us >= 1000.0) == (slow.wakeup_p99_us + 10.0 >= 1000.0)
    # 100 kHz: a 10 us period, shorter than any tick of this loop (tens of microseconds of Python)
    fast = calibrate_rate(_wall_loop(100_000.0))
    assert not fast.holds and fast.tick_mean_us > 10.0
    assert fast.describe().startswith("100000 Hz cannot be held here: a tick takes ")
    assert "; > the 10 us period" in fast.describe()
