"""StaleInputs: an input silent beyond the stale time is reported once per episode, and its
return once."""
from __future__ import annotations

from feed_axis_sim.sim.runtime import STALE_S
from feed_axis_sim.sim.runtime.stale import StaleInputs


def test_each_silent_episode_is_reported_once_and_its_end_once(clock):
    s = StaleInputs(("setpoint", "state"), clock)
    s.arrived("state")
    s.arrived("setpoint")
    clock.advance(STALE_S)
    assert s.went_stale() == []                             # at the stale time: not yet
    s.arrived("setpoint")
    clock.advance(1e-3)
    (name, age), = s.went_stale()                           # each input on its own
    assert name == "state" and age > STALE_S
    clock.advance(5.0)
    assert [n for n, _ in s.went_stale()] == ["setpoint"]   # state: the same episode
    assert s.stale == {"setpoint": True, "state": True}
    assert s.arrived("state") and not s.arrived("state")
    clock.advance(1.0)
    assert [n for n, _ in s.went_stale()] == ["state"]      # a new episode


def test_an_input_that_never_came_is_not_stale(clock):
    s = StaleInputs(("state",), clock)
    clock.advance(10.0)
    assert s.went_stale() == [] and s.age("state") == 0.0
