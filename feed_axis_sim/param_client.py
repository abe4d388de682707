"""``feed-axis-sim param get|set``: runtime parameters of a running node, as ``ros2 param`` does.

Talks to the node's standard parameter services (rcl_interfaces), so it works against any
ROS 2 node; the node validates and answers with a reason when it refuses.
"""
from __future__ import annotations

import difflib
from contextlib import contextmanager
from typing import Any, Callable, Iterator

from feed_axis_sim.params import ParameterError, parse_value

__all__ = ["ANSWER_TIMEOUT_S", "set_parameter", "get_parameter"]

#: how long a node may take to appear and to answer [s]: a busy node serves its parameter
#: services between the stream callbacks queued before them
ANSWER_TIMEOUT_S = 10.0


@contextmanager
def _session(node_name: str, timeout: float) -> Iterator[Callable[[str, Any, type], Any]]:
    """A client node for the duration of the block; yields call(service, request, srv_type)."""
    import rclpy
    rclpy.init()
    try:
        node = rclpy.create_node("feed_axis_sim_param_client")
        name = node_name if node_name.startswith("/") else "/" + node_name

        def call(service: str, request: Any, srv_type: type) -> Any:
            client: Any = node.create_client(srv_type, f"{name}/{service}")
            if not client.wait_for_service(timeout_sec=timeout):
                raise TimeoutError(f"node '{name}' is not running (no {service} service)")
            future = client.call_async(request)
            rclpy.spin_until_future_complete(node, future, timeout_sec=timeout)
            if not future.done():
                raise TimeoutError(f"node '{name}' did not answer {service}")
            return future.result()
        yield call
    finally:
        rclpy.shutdown()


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
    from rcl_interfaces.msg import Parameter
    from rcl_interfaces.srv import ListParameters, SetParameters
    req = SetParameters.Request(parameters=[Parameter(name=name, value=_to_parameter_value(parse_value(text)))])
    with _session(node, timeout) as call:
        r = call("set_parameters", req, SetParameters).results[0]
        if r.successful:
            return True, r.reason
        # rclpy's reason for an undeclared name does not name it: say so, with the nearest one
        names = call("list_parameters", ListParameters.Request(), ListParameters).result.names
    if name not in names:
        near = difflib.get_close_matches(name, names, n=1, cutoff=0.6)
        return False, f"parameter '{name}' is not a parameter of this node" + (
            f" (did you mean '{near[0]}'?)" if near else "")
    return False, r.reason


def get_parameter(node: str, name: str, timeout: float = ANSWER_TIMEOUT_S) -> Any:
    from rcl_interfaces.srv import GetParameters
    from rclpy.parameter import parameter_value_to_python
    with _session(node, timeout) as call:
        res = call("get_parameters", GetParameters.Request(names=[name]), GetParameters)
    if not res.values:           # rclpy answers an undeclared name with no values
        raise ParameterError(name, f"not a parameter of node '{node}'")
    return parameter_value_to_python(res.values[0])
