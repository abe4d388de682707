"""The stop request of a node process: SIGINT or SIGTERM, noted, never raised.

Installed by the executables' entry points (:mod:`feed_axis_sim.nodes.entry`) before the
node's imports, and by :func:`feed_axis_sim.nodes.run.run_nodes`: a Ctrl-C of
``ros2 launch`` ends a node with 0 whether it arrives during start-up or in the run, and the
recorder closes its bag. The default handler would raise KeyboardInterrupt inside an import
(rclpy, numpy and scipy take a second or more on a loaded machine): exit -2.
"""
from __future__ import annotations

import signal
import time

__all__ = ["REQUESTED", "STARTED_NS", "install"]

#: the signals received, in order (empty: run on)
REQUESTED: list[int] = []

#: [ns, monotonic] when the process took its stop signals over (its start; None: not yet):
#: the start-up timeout counts from it
STARTED_NS: int | None = None


def install() -> None:
    global STARTED_NS
    if STARTED_NS is None:
        STARTED_NS = time.monotonic_ns()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda signum, _frame: REQUESTED.append(signum))
