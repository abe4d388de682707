"""``feed-axis-sim param get|set``: runtime parameters of a running node, as ``ros2 param`` does.

Talks to the node's standard parameter services (rcl_interfaces), so it works against any
ROS 2 node; the node validates and answers with a reason when it refuses.
"""
from __future__ import annotations

import difflib
from typing import Any

from feed_axis_sim.params import ParameterError, parse_value

__all__ = ["ANSWER_TIMEOUT_S", "ParameterClient", "set_parameter", "get_parameter"]

#: how long a node may take to appear and to answer [s]: a busy node serves its parameter
#: services between the stream callbacks queued before them
ANSWER_TIMEOUT_S = 10.0


class ParameterClient:
    """A client of one node's parameter services over one ROS context, for several calls
    (``param get|set`` makes one per command, as ``ros2 param`` does; discovering a busy
    node's services is most of a call's time). A context manager; ``get`` and ``set`` as
    :func:`get_parameter` and :func:`set_parameter`."""

    def __init__(self, node_name: str, timeout: float = ANSWER_TIMEOUT_S) -> None:
        self.name = node_name if node_name.startswith("/") else "/" + node_name
        self.timeout = timeout
        self._clients: dict[str, Any] = {}

    def __enter__(self) -> "ParameterClient":
        import rclpy
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor
        self._context = Context()
        rclpy.init(context=self._context)
        try:
            self._node = rclpy.create_node("feed_axis_sim_param_client", context=self._context)
            self._executor = SingleThreadedExecutor(context=self._context)
            self._executor.add_node(self._node)
        except BaseException:
            self._context.try_shutdown()
            raise
        return self

    def __exit__(self, *exc: object) -> None:
        self._executor.shutdown()
        self._node.destroy_node()
        self._context.try_shutdown()

    def _call(self, service: str, request: Any, srv_type: type) -> Any:
        client = self._clients.get(service)
        if client is None:
            client = self._clients[service] = self._node.create_client(srv_type, f"{self.name}/{service}")
            if not client.wait_for_service(timeout_sec=self.timeout):
                raise TimeoutError(f"node '{self.name}' is not running (no {service} service)")
        future = client.call_async(request)
        self._executor.spin_until_future_complete(future, timeout_sec=self.timeout)
        if not future.done():
            raise TimeoutError(f"node '{self.name}' did not answer {service}")
        return future.result()

    def set(self, name: str, text: str) -> tuple[bool, str]:
        """Set ``name`` to the YAML-read ``text``; returns (accepted, reason)."""
        from rcl_interfaces.msg import Parameter
        from rcl_interfaces.srv import ListParameters, SetParameters
        req = SetParameters.Request(parameters=[Parameter(name=name, value=_to_parameter_value(parse_value(text)))])
        r = self._call("set_parameters", req, SetParameters).results[0]
        if r.successful:
            return True, r.reason
        # rclpy's reason for an undeclared name does not name it: say so, with the nearest one
        names = self._call("list_parameters", ListParameters.Request(), ListParameters).result.names
        if name not in names:
            near = difflib.get_close_matches(name, names, n=1, cutoff=0.6)
            return False, f"parameter '{name}' is not a parameter of this node" + (
                f" (did you mean '{near[0]}'?)" if near else "")
        return False, r.reason

    def get(self, name: str) -> Any:
        """The value of ``name``."""
        from rcl_interfaces.srv import GetParameters
        from rclpy.parameter import parameter_value_to_python
        res = self._call("get_parameters", GetParameters.Request(names=[name]), GetParameters)
        if not res.values:           # rclpy answers an undeclared name with no values
            raise ParameterError(name, f"not a parameter of node '{self.name.lstrip('/')}'")
        return parameter_value_to_python(res.values[0])


def _to_parameter_value(value: Any) -> Any:
    from rcl_interfaces.msg import ParameterType, ParameterValue
    v = ParameterValue()
    if isinstance(value, bool):
        v.type, v.bool_value = ParameterType.PARAMETER_BOOL, value
    elif isinstance(value, int):
        v.type, v.integer_value = ParameterType.PARAMETER_INTEGER, value
    elif isinstance(value, float):
        v.type, v.double_value = ParameterType.PARAMETER_DOUBLE, value
    elif isinstance(value, str):
        v.type, v.string_value = ParameterType.PARAMETER_STRING, value
    elif isinstance(value, list) and all(isinstance(e, float) for e in value):
        v.type, v.double_array_value = ParameterType.PARAMETER_DOUBLE_ARRAY, value
    else:
        raise ValueError(f"unsupported parameter value {value!r}")
    return v


def set_parameter(node: str, name: str, text: str, timeout: float = ANSWER_TIMEOUT_S) -> tuple[bool, str]:
    """Set ``name`` on ``node`` to the YAML-read ``text``; returns (accepted, reason)."""
    with ParameterClient(node, timeout) as client:
        return client.set(name, text)


def get_parameter(node: str, name: str, timeout: float = ANSWER_TIMEOUT_S) -> Any:
    """The value of ``name`` on ``node``."""
    with ParameterClient(node, timeout) as client:
        return client.get(name)
