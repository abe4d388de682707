"""The bag layer's scene writer: TFMessage CDR written directly equals rosbags' serialisation,
the fields it reads from a recorded message equal rosbags' decode, and a recorder's CDR path
writes what the batch path writes."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from feed_axis_sim.bag.scene import TF_TYPE, Frame, SceneWriter, _FieldDecoder, tf_cdr, tf_message
from feed_axis_sim.bag.typestore import MSG_PACKAGE, typestore

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.parametrize("names", [[], [("a", "bc")], [("machine", "beam"), ("beam", "ram"), ("ram", "headstock")],
                                   [("stage", "table_with_a_long_name_7"), ("x" * 13, "")]])
@pytest.mark.parametrize("stamp_ns", [0, 1_234_567_891, 2_500_000_000])
def test_tf_cdr_is_rosbags_serialisation_of_the_message(names, stamp_ns):
    rng = np.random.default_rng(len(names) + stamp_ns % 7)
    frames = [Frame(p, c, tuple(rng.normal(size=3)), tuple(rng.normal(size=4))) for p, c in names]
    ts = typestore()
    assert tf_cdr(stamp_ns, frames) == bytes(ts.serialize_cdr(tf_message(ts, stamp_ns, frames), TF_TYPE))


def test_the_fields_read_from_a_recorded_message_are_rosbags_decode(tmp_path):
    from feed_axis_sim.bag.reader import iter_raw
    from feed_axis_sim.params import load_run_config
    from feed_axis_sim.sim.batch import simulate
    cfg = load_run_config(ROOT / "config" / "gantry.yaml").with_overrides(duration=0.6)
    simulate(cfg, record=tmp_path / "g", keep=False)
    ts = typestore()
    for name, fields, topic in (("PlantState", ("axis_position",), "/state"),
                                ("TcpDeviation", ("nominal", "deviation"), "/tcp_deviation")):
        dec = _FieldDecoder(ts, name, fields)
        for _, _, _, data in iter_raw(tmp_path / "g", [topic]):
            msg = ts.deserialize_cdr(data, f"{MSG_PACKAGE}/msg/{name}")
            assert all(np.array_equal(a, getattr(msg, f)) for a, f in zip(dec(data), fields))


def test_the_recorders_cdr_path_writes_what_the_batch_path_writes(tmp_path):
    pytest.importorskip("xacro")
    from feed_axis_sim.bag.reader import iter_raw
    from feed_axis_sim.description.scene import run_scene
    from feed_axis_sim.params import load_run_config
    from feed_axis_sim.sim.batch import simulate
    cfg = load_run_config(ROOT / "config" / "servo_axis.yaml").with_overrides(duration=0.5)
    frames, why = run_scene(cfg)
    assert frames is not None, why
    simulate(cfg, record=tmp_path / "s", keep=False, scene=frames)
    written: list = []
    w = SceneWriter(frames, lambda *a: written.append(a))
    recorded = []
    for topic, _, t, data in iter_raw(tmp_path / "s"):
        if topic in ("/robot_description", "/tf", "/tf_static"):
            recorded.append((topic, t, data))
        else:
            w.record_cdr(topic, t, data)
    assert sorted(written) == sorted(recorded) and len(recorded) == 2 + 50 + 50
