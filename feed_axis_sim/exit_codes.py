"""The exit status of `feed-axis-sim` and of every node process, one table (README, docs/faults.md)."""
from __future__ import annotations

__all__ = ["OK", "FAILED", "PARAMETER", "BAG", "DIVERGED", "INTERRUPTED", "MEANING"]

OK = 0
FAILED = 1          # a node failed or stalled, a bounded wait ran out, a refusal, compare beyond tolerance
PARAMETER = 2       # a parameter file or value was refused
BAG = 3             # a bag cannot be written or read, or misses messages
DIVERGED = 4        # the simulation diverged
INTERRUPTED = 130   # SIGINT / SIGTERM of feed-axis-sim (a node process ends with 0)

MEANING = {OK: "success", FAILED: "a node failed", PARAMETER: "a bad parameter", BAG: "a bag problem",
           DIVERGED: "the simulation diverged", INTERRUPTED: "interrupted"}
