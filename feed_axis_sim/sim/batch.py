"""`simulate`: one configuration in one process, optionally recorded in the suite's bag format."""
from __future__ import annotations

from pathlib import Path
from typing import Any, Callable

from feed_axis_sim.bag.qos import Qos, derived_profile, status_profile, stream_profile
from feed_axis_sim.bag.scene import SceneFramesLike, SceneWriter, scene_topics
from feed_axis_sim.bag.selection import TopicSelection
from feed_axis_sim.bag.writer import BagWriter, run_info
from feed_axis_sim.params import RunConfig, to_plain
from feed_axis_sim.sim.machine import Machine
from feed_axis_sim.sim.machines import build_machine, topic_types
from feed_axis_sim.sim.schedule import BatchResult, run_batch

__all__ = ["simulate", "bag_topics", "bag_qos"]


def bag_topics(machine: Machine, namespace: str = "") -> dict[str, str]:
    """Recorded topic name -> message type, for the machine's streams the config records
    (``recording.topics`` in their order, then those ``recording.regex`` matches; other
    topics exist on a ROS graph only)."""
    ns = namespace.rstrip("/")
    types = topic_types(machine)
    sel = TopicSelection.from_params(machine.cfg.recording, ns)
    order = [t for t in machine.cfg.recording.topics if t in types] + list(types)
    return {f"{ns}/{t}": types[t][0] for t in dict.fromkeys(order) if sel.selects(f"{ns}/{t}")}


def bag_qos(topics: dict[str, str]) -> dict[str, list[Qos]]:
    """The offered QoS profile of each of the suite's streams in lockstep, which a batch run
    stands for (run_status transient local)."""
    return {t: [status_profile() if t.rsplit("/", 1)[-1] == "run_status" else stream_profile("lockstep")]
            for t in topics}


def simulate(cfg: RunConfig, record: str | Path | None = None, command_line: list[str] | None = None,
             progress: Callable[[int, int], None] | None = None, keep: bool = True,
             scene: SceneFramesLike | None = None) -> BatchResult:
    """Run the configuration ``cfg`` in this process (:func:`run_batch`), optionally recording a bag.

    Parameters
    ----------
    cfg : RunConfig
        The run's configuration: machine, parameter sections, rates, recording.
    record : str or Path, optional
        Bag to write; it receives the topics of ``cfg.recording.topics`` in schedule order,
        with the run's info (machine, parameters, rates, ``command_line``).
    command_line : list of str, optional
        Stored in the bag's run info.
    progress : callable, optional
        ``progress(tick, ticks)``, called every 1000 control ticks.
    keep : bool
        Also collect every record in the result (``records``).
    scene : SceneFramesLike, optional
        The machine's frames (:func:`feed_axis_sim.description.scene.run_scene`): the bag then
        holds ``robot_description``, ``tf_static`` and ``tf`` from the recorded states and deviations.

    Returns
    -------
    BatchResult
        The records per topic (if ``keep``), tick count and wall time.
    """
    machine = build_machine(cfg)
    if record is None:
        return run_batch(machine, progress=progress, keep=keep)
    topics = bag_topics(machine)
    recorded = {t.lstrip("/") for t in topics}
    frames = scene if "state" in recorded else None
    info = run_info(cfg.machine, "batch", cfg.sections, to_plain(cfg.rates), command_line, cfg.source)
    rec = cfg.recording
    scene_t = scene_topics() if frames else {}
    with BagWriter(record, {**topics, **scene_t}, info, compression=rec.compression,
                   qos={**bag_qos(topics), **{t: [derived_profile(t)] for t in scene_t}},
                   max_bag_size=rec.max_bag_size, max_bag_duration=rec.max_bag_duration) as bag:
        writer = SceneWriter(frames, bag.write_cdr) if frames else None

        def sink(topic: str, rec: Any) -> None:
            if topic in recorded:
                bag.write_record("/" + topic, rec)
                if writer is not None:
                    writer.record(topic, rec)
        return run_batch(machine, sink=sink, progress=progress, keep=keep)
