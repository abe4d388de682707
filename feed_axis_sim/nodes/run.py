"""main() of the node executables: init, create the nodes, spin them on one executor until
every suite node has finished, close their outputs, tear down within a bound."""
from __future__ import annotations

import faulthandler
import sys
import time
from typing import Any, Callable, Iterable, Protocol, runtime_checkable

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions
from rclpy.task import Future

from feed_axis_sim import exit_codes
from feed_axis_sim.nodes import stop
from feed_axis_sim.params import ParameterError

__all__ = ["NODE_TEARDOWN_S", "STOP_GRACE_S", "RunningNode", "run_node", "run_nodes"]


#: how long the DDS teardown of a finished node may take before its process leaves [s]
NODE_TEARDOWN_S = 10.0

#: [s] after the first SIGINT / SIGTERM of a realtime run, how long its nodes may take to end
#: it in order (the plant's DONE, the recorder's last messages, ~0.5 s) before they stop at once
STOP_GRACE_S = 2.0


@runtime_checkable
class RunningNode(Protocol):
    """A node with a run of its own (the suite's nodes, :class:`~feed_axis_sim.nodes.suite_node.SuiteNode`):
    it says when it has finished and with which exit code, and closes its outputs on the way out."""

    finished: bool
    exit_code: int
    #: done when the node finishes (run_nodes spins until then)
    finished_future: Future

    def on_stop_request(self) -> bool:
        """The first stop request: True when the node ends its run in order (it finishes later)."""

    def close_outputs(self) -> None:
        """Close what the node writes (its bag, its report), before the DDS teardown."""


def run_node(factory: Callable[[], Node], args: list[str] | None = None) -> int:
    """main() of every node: :func:`run_nodes` with this one node."""
    return run_nodes([factory], args)


def run_nodes(factories: Iterable[Callable[[], Node]], args: list[str] | None = None,
              report: Callable[[int], None] | None = None) -> int:
    """Init, create the nodes, spin them on one EventsExecutor until every suite node has
    finished; the exit code is the first non-zero one of theirs (2 for a refused parameter).

    SIGINT and SIGTERM end the spin loop between callbacks (rclpy's own handler would
    invalidate the context under a running callback), then the nodes close their outputs
    (the recorder its bag) and are destroyed: an interrupted node ends with 0. A realtime
    run that has started ends in order on the first signal (``on_stop_request``: the plant
    says DONE, the recorder records until then), for at most STOP_GRACE_S. ``report``
    gets the exit code before the DDS teardown.
    """
    stop.install()
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    code = exit_codes.OK
    nodes: list[Node] = []
    try:
        for factory in factories:
            nodes.append(factory())
        # the container's own node has no run
        suite = [n for n in nodes if isinstance(n, RunningNode)]
        executor = _executor()
        for n in nodes:
            executor.add_node(n)
        stop_at: float | None = None
        while rclpy.ok():
            if stop.REQUESTED and stop_at is None:
                # the first signal: a realtime run ends in order (the plant's DONE, the
                # recorder's last messages); a second one, or STOP_GRACE_S, stops at once
                ending = [n.on_stop_request() for n in suite if not n.finished]
                if not any(ending):
                    break
                stop_at = time.monotonic() + STOP_GRACE_S
            if stop_at is not None and (len(stop.REQUESTED) > 1 or time.monotonic() > stop_at):
                break
            pending = [n for n in suite if not n.finished]
            if not pending or any(n.finished and n.exit_code for n in suite):
                break           # composed: one node's failure ends the process, as a process's would
            # the executor's own loop until a node finishes, checking for a signal each 0.1 s
            # (spin_once returns after every event: its Python loop cost a share of a core)
            executor.spin_until_future_complete(pending[0].finished_future, timeout_sec=0.1)
        code = next((n.exit_code for n in suite if n.exit_code), exit_codes.OK)
    except ParameterError as err:
        print(f"[{sys.argv[0].rsplit('/', 1)[-1]}] error: {err}", file=sys.stderr)
        code = exit_codes.PARAMETER
    except (ExternalShutdownException, KeyboardInterrupt):
        code = exit_codes.OK
    finally:
        for n in nodes:
            if isinstance(n, RunningNode):
                n.close_outputs()
        if report is not None:
            report(code)
        # Fast DDS can busy-spin for minutes deleting the participant while a discovery
        # callback is in flight, in C, where no Python signal handler runs. The work is done
        # by now (report written, bag closed): faulthandler's C thread dumps the stacks and
        # exits (1). The launcher does not wait that long (launcher.TEARDOWN_S).
        faulthandler.dump_traceback_later(NODE_TEARDOWN_S, exit=True)
        for n in nodes:
            n.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
        faulthandler.cancel_dump_traceback_later()
    return code


def _executor() -> Any:
    """rclpy's EventsExecutor where it has one (its loop is in C++), else the single-threaded one."""
    try:
        from rclpy.experimental.events_executor import EventsExecutor
    except ImportError:
        return SingleThreadedExecutor()
    return EventsExecutor()
