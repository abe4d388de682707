"""`simulate`: one configuration in one process, optionally recorded in the suite's bag format."""
from __future__ import annotations

from pathlib import Path
from typing import Any, Callable

from feed_axis_sim.bag.scene import SceneWriter, run_scene, scene_topics
from feed_axis_sim.bag.writer import BagWriter, run_info
from feed_axis_sim.params import RunConfig, to_plain
from feed_axis_sim.sim.machine import Machine
from feed_axis_sim.sim.machines import build_machine, topic_types
from feed_axis_sim.sim.schedule import BatchResult, run_batch

__all__ = ["simulate", "bag_topics"]


def bag_topics(machine: Machine, namespace: str = "") -> dict[str, str]:
    """Recorded topic name -> message type, for the topics the config records."""
    ns = namespace.rstrip("/")
    types = topic_types(machine)
    return {f"{ns}/{t}": types[t][0] for t in machine.cfg.recording.topics}


def simulate(cfg: RunConfig, record: str | Path | None = None, command_line: list[str] | None = None,
             progress: Callable[[int, int], None] | None = None, keep: bool = True) -> BatchResult:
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
    # the scene (robot_description, tf_static, tf) from the recorded states and deviations
    frames, _ = run_scene(cfg) if "state" in recorded else (None, "")
    info = run_info(cfg.machine, "batch", cfg.sections, to_plain(cfg.rates), command_line, cfg.source)
    with BagWriter(record, {**topics, **(scene_topics() if frames else {})}, info,
                   compression=cfg.recording.compression) as bag:
        scene = SceneWriter(frames, bag.write_cdr) if frames else None

        def sink(topic: str, rec: Any) -> None:
            if topic in recorded:
                bag.write_record("/" + topic, rec)
                if scene is not None:
                    scene.record(topic, rec)
        return run_batch(machine, sink=sink, progress=progress, keep=keep)
