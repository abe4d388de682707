"""StaleInputs: an input silent beyond the stale time is reported once per episode, and its
return once."""
from __future__ import annotations

from feed_axis_sim.sim.runtime import STALE_S
from feed_axis_sim.sim.runtime.stale import StaleInputs


def test_each_silent_episode_is_reported_once_and_its_end_once():
    s = StaleInputs(("state", "setpoint"))
    assert not s.went_stale("state", STALE_S)               # at the stale time: not yet
    assert s.went_stale("state", STALE_S + 1e-3)
    assert not s.went_stale("state", 5.0)                   # the same episode
    assert not s.went_stale("setpoint", 0.01) and not s.stale["setpoint"]     # each input on its own
    assert s.resumed("state") and not s.resumed("state")
    assert s.went_stale("state", 1.0)                       # a new episode
