"""A node's run_status samples: its name, machine and mode, seq counted per node."""
from __future__ import annotations

from feed_axis_sim.basics.records import StatusSample
from feed_axis_sim.basics.timebase import NS_PER_S

__all__ = ["StatusSource"]


class StatusSource:
    """Builds the run_status samples of one node, numbered from 0."""

    def __init__(self, node: str, machine: str, mode: str) -> None:
        self.node, self.machine, self.mode = node, machine, mode
        self.seq = -1

    def sample(self, state: int, sim_time: float = 0.0, wall: float = 0.0, cycles: int = 0,
               message: str = "", origin: float = 0.0) -> StatusSample:
        """The next status.

        Parameters
        ----------
        state : int
            StatusSample.STARTING, RUNNING, DONE or FAULT.
        sim_time : float
            [s] Simulated time (the stamp, rounded to ns).
        wall : float
            [s] Wall time since the run started.
        cycles : int
            Control periods done.
        message : str
            What happened.
        origin : float
            [s] Realtime: the plant's tick 0 on the loop clock (0: not given).
        """
        self.seq += 1
        return StatusSample(int(round(sim_time * NS_PER_S)), self.seq, self.node, self.machine, self.mode,
                            state, sim_time, wall, cycles, message, origin)
