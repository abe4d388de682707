"""The node graph's start-up rules (feed_axis_sim/graph.py): who a run waits for, and which
subscriptions must have matched a publisher before their node says ready."""
from __future__ import annotations

from feed_axis_sim.graph import NODES, PRODUCERS, RECORDER, awaits_publisher, run_peers


def test_a_run_waits_for_the_machines_nodes_and_the_recorder_when_it_records():
    assert run_peers("", recording=False) == NODES
    assert run_peers("", recording=True) == NODES + (RECORDER,)


def test_an_explicit_wait_for_replaces_the_graphs_nodes():
    assert run_peers("axis_controller,recorder", recording=False) == ("axis_controller", RECORDER)


def test_in_lockstep_every_subscription_waits_for_a_publisher():
    assert all(awaits_publisher(t, "lockstep", ()) for t in (*PRODUCERS, "run_status"))


def test_in_realtime_a_subscription_waits_for_a_producer_of_the_run():
    # the recorder of a full run matches every stream's writer before the plant's tick 0: a
    # reader that discovers the controller's writer late would record no command at all
    peers = run_peers("", recording=True)
    assert all(awaits_publisher(t, "realtime", peers) for t in PRODUCERS)
    # a cell that feeds the setpoints itself names the nodes it runs: the setpoint input waits
    # for no one, the command (from the run's controller) still does
    peers = run_peers("axis_controller", recording=False)
    assert not awaits_publisher("setpoint", "realtime", peers)
    assert awaits_publisher("command", "realtime", peers)
    # run_status has no single producer
    assert not awaits_publisher("run_status", "realtime", run_peers("", recording=True))


def test_each_node_waits_at_start_for_the_peers_of_its_topics_and_the_plant_for_the_run():
    from feed_axis_sim.graph import start_peers
    assert start_peers("plant_integrator") == ("setpoint_generator", "axis_controller", "tcp_deviation_monitor")
    assert start_peers("plant_integrator", record=True)[-1] == "recorder"
    assert start_peers("plant_integrator", wait_for="axis_controller") == ("axis_controller",)
    assert start_peers("setpoint_generator") == ("axis_controller", "tcp_deviation_monitor", "plant_integrator")
    assert start_peers("axis_controller", record=True) == ("plant_integrator", "setpoint_generator", "recorder")
    assert start_peers("tcp_deviation_monitor") == ("setpoint_generator", "plant_integrator")
    assert start_peers("recorder") == ("setpoint_generator", "axis_controller", "plant_integrator",
                                       "tcp_deviation_monitor")


def test_the_executables_read_their_ros_parameters_from_the_command_line():
    from feed_axis_sim.nodes.entry import ros_parameter
    argv = ["x", "--ros-args", "--params-file", "f.yaml", "-p", "record:=true", "--param", "wait_for:=a,b"]
    assert ros_parameter(argv, "record") == "true" and ros_parameter(argv, "wait_for") == "a,b"
    assert ros_parameter(argv, "run_name") is None


def test_a_launch_on_one_host_selects_its_nodes_of_the_run_in_start_order():
    """``feed-axis-sim launch --nodes``: the nodes run here, in the run's start order; a name
    that is not one of the run's is refused with the run's nodes (docs/multi_host.md)."""
    import pytest

    from feed_axis_sim.launcher import select_nodes
    from feed_axis_sim.params import ParameterError
    assert select_nodes(None, record=True) == [*NODES, RECORDER]
    assert select_nodes(["recorder", "setpoint_generator"], record=True) == ["setpoint_generator", RECORDER]
    with pytest.raises(ParameterError, match="recorder is not a node of this run .the recorder runs where --record"):
        select_nodes(["recorder"], record=False)
    with pytest.raises(ParameterError, match="plant is not a node of this run; its nodes: setpoint_generator"):
        select_nodes(["plant"], record=False)
    with pytest.raises(ParameterError, match="no node given"):
        select_nodes([], record=False)


def test_in_lockstep_the_listeners_run_niced_and_the_recorder_only_while_it_records_the_suite_alone(servo_cfg):
    from feed_axis_sim.graph import OFF_CRITICAL_PATH
    from feed_axis_sim.launcher import niced_nodes
    from feed_axis_sim.params import parse_run_config, set_by_name
    from feed_axis_sim.sim.machines import build_machine
    machine = build_machine(servo_cfg)
    assert niced_nodes(servo_cfg, machine, "") == set(OFF_CRITICAL_PATH) and RECORDER in OFF_CRITICAL_PATH
    assert niced_nodes(servo_cfg, machine, "cell1") == set(OFF_CRITICAL_PATH)
    # a cell's topic publishes on its own clock: a starved recorder would lose what its
    # keep-last writer drops before delivery
    for name, value in (("recording.topics", ["state", "/pose"]), ("recording.regex", "^/joint_states$")):
        cfg = parse_run_config(set_by_name(servo_cfg.sections, name, value), servo_cfg.source)
        assert niced_nodes(cfg, machine, "") == set(OFF_CRITICAL_PATH) - {RECORDER}, name
    assert niced_nodes(servo_cfg.with_overrides(clock_mode="realtime"), machine, "") == set()
