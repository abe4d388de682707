"""The machines' robot descriptions: each xacro renders (PyPI xacro) and parses as a URDF (PyPI
yourdfpy); its joints are the parameter file's; the forward kinematics of the URDF (yourdfpy,
not the project's) at the recorded joint positions equal the tf written into the bag, and
tcp_actual - tcp_nominal is the recorded TCP deviation times the magnification."""
from __future__ import annotations

import io
import math
from pathlib import Path

import numpy as np
import pytest

from feed_axis_sim.params import ParameterError, load_parameter_file, load_run_config, parse_run_config

yourdfpy = pytest.importorskip("yourdfpy")
pytest.importorskip("xacro")

ROOT = Path(__file__).resolve().parents[2]
MACHINES = ("servo_axis", "stepper_stage", "gantry")
AXIS = {"x": [1.0, 0.0, 0.0], "y": [0.0, 1.0, 0.0], "z": [0.0, 0.0, 1.0]}


def _urdf(machine: str, **kw) -> str:
    from feed_axis_sim.description import render
    return render(load_run_config(ROOT / "config" / f"{machine}.yaml"), **kw)


def _load(text: str):
    return yourdfpy.URDF.load(io.StringIO(text), load_meshes=False, build_collision_scene_graph=False)


def _expected_joints(machine: str) -> list[dict]:
    """The joints as the parameter file gives them, read from the raw file: names, axes,
    travel, speed, and the peak force k_T i_max 2π / lead (stepper: the holding torque)."""
    p = load_parameter_file(ROOT / "config" / f"{machine}.yaml")
    ros = p["ros"]
    if machine == "servo_axis":
        lim, mot = p["limits"], p["plant"]["motor"]
        return [{"name": ros["joint_names"][0], "axis": AXIS["x"], "lower": lim["travel_min"],
                 "upper": lim["travel_max"], "velocity": lim["v_max"],
                 "effort": mot["k_T"] * mot["i_max"] * 2 * math.pi / p["plant"]["screw"]["p"]}]
    if machine == "stepper_stage":
        return [{"name": ros["joint_names"][0], "axis": AXIS["x"], "lower": ros["travel_min"][0],
                 "upper": ros["travel_max"][0], "velocity": ros["v_max"][0],
                 "effort": p["plant"]["motor"]["T_hold"] * 2 * math.pi / p["plant"]["screw"]["lead"]}]
    d = p["drives"]
    return [{"name": n, "axis": AXIS[a], "lower": ros["travel_min"][i], "upper": ros["travel_max"][i],
             "velocity": ros["v_max"][i], "effort": d[a]["k_T"] * d[a]["i_max"] * 2 * math.pi / d[a]["p"]}
            for i, (n, a) in enumerate(zip(ros["joint_names"], "xyz"))]


@pytest.mark.parametrize("machine", MACHINES)
def test_each_xacro_renders_and_parses_as_a_urdf_with_the_files_joints(machine):
    robot = _load(_urdf(machine)).robot
    moving = {j.name: j for j in robot.joints if j.type != "fixed"}
    want = _expected_joints(machine)
    assert sorted(moving) == sorted(j["name"] for j in want)
    for w in want:
        j = moving[w["name"]]
        assert j.type == "prismatic"
        assert np.allclose(j.axis, w["axis"])
        assert (j.limit.lower, j.limit.upper, j.limit.velocity) == pytest.approx((w["lower"], w["upper"], w["velocity"]))
        assert j.limit.effort == pytest.approx(w["effort"], rel=1e-12)
    cfg = load_parameter_file(ROOT / "config" / f"{machine}.yaml")
    links = {link.name for link in robot.links}
    assert cfg["ros"]["frame_id"] in links and "tool" in links
    # the base frame is the root: every link hangs from it
    assert {j.child for j in robot.joints} == links - {cfg["ros"]["frame_id"]}


def test_the_gantry_has_the_papers_bodies_with_table_1s_masses_and_inertias():
    robot = _load(_urdf("gantry")).robot
    links = {link.name: link for link in robot.links}
    # Table 1: beam m1, ram m2, headstock m3, tool m4; the inertias in machine axes (docs/gantry.md)
    for name, m, J in (("beam", 1454.0, (92.0, 969.0, 923.0)), ("ram", 240.0, (12.0, 19.0, 8.0)),
                       ("headstock", 638.0, (206.0, 210.0, 14.0)), ("tool", 8.0, None)):
        inertial = links[name].inertial
        assert inertial.mass == pytest.approx(m)
        if J is not None:
            assert np.diag(inertial.inertia) == pytest.approx(J)
    # the beam's inertia-equivalent box: 2.72 m along X (its rails 2.32 m apart, Table 1's L)
    (box,) = [v.geometry.box.size for v in links["beam"].visuals]
    assert box[0] == pytest.approx(2.725, abs=1e-3) and box[0] > 2.32


def _fk(urdf, frame: str, positions: dict[str, float]) -> np.ndarray:
    """yourdfpy's forward kinematics of ``frame`` at ``positions``, on a fresh model: its scene
    graph (trimesh) keeps a cached transform through an update smaller than its merge tolerance
    (1e-8), which the stepper's nanometre steps between two frames are."""
    fresh = yourdfpy.URDF(robot=urdf.robot, load_meshes=False)
    fresh.update_cfg(positions)
    return fresh.get_transform(frame_to=frame, frame_from=fresh.base_link)


@pytest.mark.parametrize("machine", MACHINES)
def test_the_tool_frame_is_the_machines_nominal_tcp_at_the_joint_positions(machine):
    """The URDF's tool at joint positions g is the TCP the monitor calls nominal at g."""
    urdf = _load(_urdf(machine))
    cfg = load_run_config(ROOT / "config" / f"{machine}.yaml")
    names = cfg.ros.joint_names
    rng = np.random.default_rng(3)
    from feed_axis_sim.description import joint_specs
    specs = joint_specs(cfg)
    for _ in range(5):
        g = np.array([rng.uniform(j.lower, j.upper) for j in specs])
        tool = _fk(urdf, "tool", dict(zip(names, g)))[:3, 3]
        if machine == "gantry":
            from feed_axis_sim.sim.machines import build_machine
            nominal = build_machine(cfg).plant_model.tcp_nominal(g)
        else:
            nominal = np.array([g[0], 0.0, 0.0])
        assert tool == pytest.approx(nominal, abs=1e-12)


#: [s] recorded runs: the gantry's X-Z move has begun at 0.5 s, the servo axis has left mid-stroke
RUN_S = {"servo_axis": 0.6, "stepper_stage": 0.0, "gantry": 1.2}


def _record(machine: str, path: Path):
    from feed_axis_sim.description.scene import run_scene
    from feed_axis_sim.sim.batch import simulate
    cfg = load_run_config(ROOT / "config" / f"{machine}.yaml").with_overrides(duration=RUN_S[machine])
    simulate(cfg, record=path, keep=False, scene=run_scene(cfg)[0])
    return path, cfg


@pytest.fixture(scope="module")
def gantry_bag(tmp_path_factory):
    """A batch run of the gantry recorded (1.2 s)."""
    return _record("gantry", tmp_path_factory.mktemp("scene") / "gantry")


@pytest.fixture(scope="module", params=MACHINES)
def machine_bag(request, tmp_path_factory):
    """A recorded batch run of each machine."""
    if request.param == "gantry":
        return request.getfixturevalue("gantry_bag")
    return _record(request.param, tmp_path_factory.mktemp("scene") / request.param)


def _compose(chain: list[np.ndarray]) -> np.ndarray:
    out = np.eye(4)
    for T in chain:
        out = out @ T
    return out


def _matrix(tr) -> np.ndarray:
    x, y, z, w = tr.rotation.x, tr.rotation.y, tr.rotation.z, tr.rotation.w
    R = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                  [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                  [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, (tr.translation.x, tr.translation.y, tr.translation.z)
    return T


def _links(cfg) -> list[str]:
    """The moving links from the base frame down, as the description chains them."""
    return {"servo_axis": ["slide"], "stepper_stage": ["table"], "gantry": ["beam", "ram", "headstock"]}[cfg.machine]


def test_the_recorded_tf_is_the_urdfs_forward_kinematics_at_the_recorded_joint_positions(machine_bag):
    from rosbags.highlevel import AnyReader
    path, cfg = machine_bag
    states, tfs, static, description = {}, [], {}, []
    with AnyReader([path]) as reader:      # rosbags' own typestore: TFMessage as any reader decodes it
        for conn, t, raw in reader.messages():
            if conn.topic not in ("/state", "/tf", "/tf_static", "/robot_description"):
                continue
            msg = reader.deserialize(raw, conn.msgtype)
            if conn.topic == "/state":
                states[t] = np.asarray(msg.axis_position)
            elif conn.topic == "/tf_static":
                static.update({x.child_frame_id: x for x in msg.transforms})
            elif conn.topic == "/robot_description":
                description.append(msg.data)
            elif msg.transforms[0].child_frame_id != "tcp_nominal":
                tfs.append((t, {x.child_frame_id: x for x in msg.transforms}))
    assert len(description) == 1 and set(static) == {"tool"}
    # at the joint_states rate over the run
    r = cfg.rates
    assert len(tfs) == -(-len(states) // (r.control_hz // r.joint_states_hz)) and len(tfs) > 10
    urdf = _load(description[0])
    links = _links(cfg)
    parents = [cfg.ros.frame_id, *links[:-1]]
    g0 = states[min(states)]
    moved = 0.0
    for t, frames in tfs:
        g = states[t]
        moved = max(moved, float(np.abs(g - g0).max()))
        assert [frames[c].header.frame_id for c in links] == parents
        chain = [_matrix(frames[c].transform) for c in links] + [_matrix(static["tool"].transform)]
        tool = _compose(chain)
        expected = _fk(urdf, "tool", dict(zip(cfg.ros.joint_names, g)))
        assert np.allclose(tool, expected, atol=1e-12), (t, tool, expected)
    assert moved > 5e-6          # the axes have moved: the frames follow them


def test_tcp_actual_minus_nominal_is_the_recorded_deviation_times_the_magnification(machine_bag):
    from feed_axis_sim.bag.reader import iter_messages
    path, cfg = machine_bag
    dev, frames = {}, []
    for topic, t, msg in iter_messages(path, ["/tcp_deviation", "/tf"]):
        if topic == "/tcp_deviation":
            dev[t] = msg
        elif msg.transforms[0].child_frame_id == "tcp_nominal":
            frames.append((t, {x.child_frame_id: x.transform.translation for x in msg.transforms}))
    r = cfg.rates
    assert len(frames) == -(-len(dev) // (r.monitor_hz // r.joint_states_hz)) and len(frames) > 10
    k = cfg.ros.tcp_magnification
    assert k == 1000.0
    peak = 0.0
    for t, f in frames:
        nom = np.array([f["tcp_nominal"].x, f["tcp_nominal"].y, f["tcp_nominal"].z])
        act = np.array([f["tcp_actual"].x, f["tcp_actual"].y, f["tcp_actual"].z])
        assert nom == pytest.approx(np.asarray(dev[t].nominal), abs=1e-15)
        assert act - nom == pytest.approx(k * np.asarray(dev[t].deviation), rel=1e-9, abs=1e-12)
        peak = max(peak, float(np.abs(dev[t].deviation).max()))
    assert peak > 0.1e-6          # the deviation the frames show is there


def test_the_magnification_is_the_files(tmp_path):
    from feed_axis_sim.description.scene import SceneFrames
    from feed_axis_sim.description import render
    m = load_parameter_file(ROOT / "config" / "servo_axis.yaml")
    m["ros"]["tcp_magnification"] = 50.0
    cfg = parse_run_config(m)
    f = SceneFrames(cfg, render(cfg)).tcp_frames((0.4, 0.0, 0.0), (2e-6, 0.0, 0.0))
    assert f[1].translation[0] - f[0].translation[0] == pytest.approx(1e-4)


def test_a_machine_without_limits_needs_the_descriptions_travel_per_joint():
    from feed_axis_sim.description import joint_specs
    m = load_parameter_file(ROOT / "config" / "gantry.yaml")
    m["ros"]["travel_min"] = [0.0, 0.0]
    with pytest.raises(ParameterError, match="ros.travel_min.*one value per joint"):
        joint_specs(parse_run_config(m))
    s = load_parameter_file(ROOT / "config" / "servo_axis.yaml")
    s["ros"]["travel_min"] = [0.0]         # the servo axis's travel is limits.travel_min
    with pytest.raises(ParameterError, match="limits.travel_min"):
        joint_specs(parse_run_config(s))


def test_joint_states_effort_is_the_force_at_the_slide():
    from feed_axis_sim.description import screw_ratios, slide_forces
    cfg = load_run_config(ROOT / "config" / "gantry.yaml")
    # 1 N m on the 20 mm-lead X screw pushes the ram with 2π / 0.02 = 314.16 N
    f = slide_forces(screw_ratios(cfg), np.array([1.0, 1.0, 1.0]))
    assert f == pytest.approx([2 * math.pi / 0.02, 2 * math.pi / 0.02, 2 * math.pi / 0.01])


@pytest.mark.parametrize("machine", MACHINES)
def test_the_shipped_views_are_generated_from_the_parameter_file(machine, tmp_path):
    import json
    import shutil
    from feed_axis_sim.description.views import write_views
    (tmp_path / "config").mkdir()
    for m in MACHINES:
        shutil.copy(ROOT / "config" / f"{m}.yaml", tmp_path / "config")
    write_views(tmp_path)
    for sub, suffix in (("foxglove", "json"), ("rviz", "rviz")):
        shipped = (ROOT / sub / f"{machine}.{suffix}").read_text()
        assert shipped == (tmp_path / sub / f"{machine}.{suffix}").read_text(), \
            "regenerate: python -m feed_axis_sim.description.views"
    layout = json.loads((ROOT / "foxglove" / f"{machine}.json").read_text())
    assert {k.split("!")[0] for k in layout["configById"]} == {"3D", "Plot"}


def _field_exists(path: str, types: dict[str, str]) -> bool:
    """``/topic.field[i]`` names a float array field of the topic's type with an index < its length."""
    from feed_axis_sim.bag.typestore import typestore
    topic, rest = path.split(".", 1)
    field = rest.split("[")[0]
    names = [f[0] for f in typestore().fielddefs[types[topic]][1]]
    return field in names


def test_the_gantry_layout_plots_fields_a_recorded_bag_has(gantry_bag):
    import json
    from feed_axis_sim.bag.reader import iter_messages, topic_types
    path, _ = gantry_bag
    types = topic_types(path)
    layout = json.loads((ROOT / "foxglove" / "gantry.json").read_text())
    three_d = layout["configById"]["3D!machine"]
    assert three_d["layers"]["urdf"]["topic"] in types and three_d["followTf"] == "machine"
    plots = [p["value"] for k, c in layout["configById"].items() if k.startswith("Plot") for p in c["paths"]]
    assert len(plots) == 9 and all(_field_exists(p, types) for p in plots)
    last = {}
    for topic, _, msg in iter_messages(path, ["/command", "/tcp_deviation", "/state"]):
        last[topic] = msg
    for p in plots:         # every index is within its array
        topic, rest = p.split(".", 1)
        field, idx = rest[:-1].split("[")
        assert int(idx) < len(getattr(last[topic], field))
    rviz = __import__("yaml").safe_load((ROOT / "rviz" / "gantry.rviz").read_text())
    vm = rviz["Visualization Manager"]
    assert vm["Global Options"]["Fixed Frame"] == "machine"
    (model,) = [d for d in vm["Displays"] if d["Class"] == "rviz_default_plugins/RobotModel"]
    assert model["Description Topic"]["Value"] == "/robot_description"
    assert model["Description Topic"]["Durability Policy"] == "Transient Local"


def test_the_gantry_is_drawn_from_the_bags_tf_and_description_in_a_small_png(gantry_bag, tmp_path):
    from feed_axis_sim.analysis.figures import MAX_BYTES, gantry_scene_figure
    path, cfg = gantry_bag
    p = gantry_scene_figure(path, tmp_path / "scene.png", cfg.ros.tcp_magnification)
    assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and 5_000 < p.stat().st_size < MAX_BYTES


def test_the_docs_figures_are_small_and_each_is_shown_in_the_docs():
    figures = sorted((ROOT / "docs" / "figures").glob("*.png"))
    assert figures, "make figures"
    text = "".join(p.read_text() for p in [ROOT / "README.md", *(ROOT / "docs").glob("*.md")])
    for f in figures:
        assert f.stat().st_size < 200_000, f
        assert f"figures/{f.name}" in text, f"{f.name} is not embedded in README.md or docs/"


def test_an_install_without_the_xacro_files_has_no_description_and_says_why(monkeypatch, tmp_path):
    from feed_axis_sim.description.scene import run_scene
    from feed_axis_sim.description import model
    monkeypatch.setattr(model, "urdf_dir", lambda: tmp_path)       # an install without share/.../urdf
    frames, why = run_scene(load_run_config(ROOT / "config" / "servo_axis.yaml"))
    assert frames is None and "cannot render the servo_axis description" in why
