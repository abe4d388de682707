"""SetpointJoin in realtime: state k goes with setpoint k (the generator runs a sample ahead);
a missing one is bridged from the newest older one, and a silent stream holds."""
from __future__ import annotations

import numpy as np
import pytest

from feed_axis_sim.basics.records import SetpointSample, StateSample
from feed_axis_sim.sim.runtime import STALE_S, SetpointJoin

T = 1e-3


def _sp(j: int, v: float = 0.1) -> SetpointSample:
    return SetpointSample(j * 1_000_000, j, ("x",), (0.4 + v * j * T,), (v,), (0.0,))


def _st(k: int) -> StateSample:
    z = np.zeros(1)
    return StateSample(k * 1_000_000, k, "servo_axis", np.zeros(13), z, z, z, z, z, z, z, z)


def _join(handled=None) -> SetpointJoin:
    return SetpointJoin(1, False, (lambda sp, st: handled.append((sp.seq, st.seq))) if handled is not None
                        else (lambda sp, st: None), handle_in_realtime=handled is not None, setpoint_period_ns=round(T * 1e9),
                        clock=lambda: 0)


def test_state_k_goes_with_setpoint_k_even_when_a_newer_one_has_arrived():
    handled = []
    join = _join(handled)
    for j in range(3):
        join.add_setpoint(_sp(j))
    join.add_state(_st(1))
    assert handled == [(1, 1)] and join.setpoint_for(_st(2)).seq == 2


def test_a_missing_setpoint_is_the_newest_older_one_continued():
    join = _join()
    join.add_setpoint(_sp(0))
    join.add_setpoint(_sp(1))
    sp = join.setpoint_for(_st(4))                       # 2, 3 and 4 lost
    assert sp.position[0] == pytest.approx(_sp(4).position[0], abs=1e-15) and sp.velocity == (0.1,)


def test_a_silent_stream_holds_beyond_the_stale_time():
    join = _join()
    join.add_setpoint(_sp(0))
    k = int(STALE_S / T) + 5
    sp = join.setpoint_for(_st(k))
    assert sp.velocity == (0.0,) and sp.position[0] == pytest.approx(0.4 + 0.1 * STALE_S)


def test_only_the_recent_setpoints_are_kept():
    join = _join()
    for j in range(1000):
        join.add_setpoint(_sp(j))
    assert len(join.recent) == SetpointJoin.RECENT and max(join.recent) == 999
