"""The Python work of one lockstep tick on the critical path, without DDS.

The servo axis's reference cycle, tick by tick, through what the plant and the controller
nodes do with each message: the plant observes, converts and serialises state k, the
controller deserialises, converts and checks it, computes command k and serialises it, the
plant deserialises, converts, checks and integrates it. Baseline, in the same run: rclpy's
(de)serialisation of the same two messages alone (part of the middleware floor). Prints
``name: value unit (baseline: value, ratio: r)`` lines, and each part in us per tick.

    .venv/bin/python bench/tick_work.py [--ticks N]
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--ticks", type=int, default=3000)
    n = ap.parse_args().ticks
    import feed_axis_sim.msg as fam
    from rclpy.serialization import deserialize_message, serialize_message

    from feed_axis_sim.nodes.conversion import msg_to_record, record_to_msg
    from feed_axis_sim.params import load_run_config
    from feed_axis_sim.sim.inputs import InputCheck
    from feed_axis_sim.sim.machines import build_machine
    from feed_axis_sim.basics.records import CommandSample, StateSample

    cfg = load_run_config(ROOT / "config" / "servo_axis.yaml")
    m = build_machine(cfg)
    plant, ctrl, gen = m.plant_stage(), m.controller_stage(), m.setpoint_stage()
    plant.warm_up()
    check = InputCheck(m)
    d_sp = cfg.rates.divider(cfg.rates.setpoint_hz)
    setpoints = [gen.sample(j) for j in range(-(-n // d_sp))]
    parts = dict.fromkeys(("plant observe", "state out", "state serialisation", "state in", "controller", "command out",
                           "command serialisation", "command in", "plant step"), 0.0)
    clock = time.perf_counter

    def hop(rec, msg_cls, rec_cls, accept, names):
        """One message from its record to the receiver's checked record, each part timed."""
        t0 = clock()
        msg = record_to_msg(rec, msg_cls)
        t1 = clock()
        msg = deserialize_message(serialize_message(msg), msg_cls)
        t2 = clock()
        rec = msg_to_record(msg, rec_cls)
        assert not accept(rec)
        t3 = clock()
        for key, dt in zip(names, (t1 - t0, t2 - t1, t3 - t2)):
            parts[key] += dt
        return rec

    x, u = plant.initial_state(), np.zeros(plant.n_inputs)
    for k in range(n):
        t0 = clock()
        st = plant.observe(x, u, k, cfg.rates.control_hz)
        parts["plant observe"] += clock() - t0
        st = hop(st, fam.PlantState, StateSample, check.state, ("state out", "state serialisation", "state in"))
        t0 = clock()
        cmd = ctrl.update(setpoints[k // d_sp], st)
        parts["controller"] += clock() - t0
        cmd = hop(cmd, fam.DriveCommand, CommandSample, check.command,
                  ("command out", "command serialisation", "command in"))
        t0 = clock()
        x = plant.advance(x, cmd)
        u = np.asarray(cmd.voltage, dtype=float)
        parts["plant step"] += clock() - t0
    per = {k: v / n for k, v in parts.items()}
    serial = per["state serialisation"] + per["command serialisation"]
    own = sum(per.values()) - serial
    print(f"tick_work_own: {own * 1e6:.4g} us (baseline: {serial * 1e6:.4g} us, ratio: {own / serial:.3g})"
          f"  [servo axis, {n} ticks of the reference cycle: the nodes' own work per tick (conversions, input "
          "checks, controller, plant step); baseline: rclpy's serialisation and deserialisation of the tick's "
          "state and command]", flush=True)
    print("tick_work_parts: " + ", ".join(f"{k} {v * 1e6:.1f} us" for k, v in per.items()), flush=True)


if __name__ == "__main__":
    main()
