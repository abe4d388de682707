"""Realtime scheduling of a node process: SCHED_FIFO for the nodes on the critical path."""
from __future__ import annotations

import os

__all__ = ["REALTIME_CRITICAL", "set_realtime_priority", "scheduling"]

#: the nodes on the realtime critical path (ros.realtime_priority applies to them)
REALTIME_CRITICAL = ("plant_integrator", "axis_controller", "setpoint_generator")


def set_realtime_priority(priority: int) -> str:
    """SCHED_FIFO at ``priority`` for every thread of this process (the executor's and the
    middleware's: a message is only as timely as the thread that receives it); "" when
    granted, else why not (without the privilege the process runs on at normal priority)."""
    try:
        for tid in os.listdir("/proc/self/task"):
            os.sched_setscheduler(int(tid), os.SCHED_FIFO, os.sched_param(priority))
    except (OSError, AttributeError) as err:
        return str(err)
    return ""


def scheduling() -> str:
    """This process's scheduling, for the node report: "SCHED_FIFO <priority>" or "normal"."""
    if os.sched_getscheduler(0) == os.SCHED_FIFO:
        return f"SCHED_FIFO {os.sched_getparam(0).sched_priority}"
    return "normal"
