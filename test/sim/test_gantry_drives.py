"""The gantry's feed drives (config/gantry.yaml drives.*): catalogue data, closed-loop margins,
and the paper's motion (seed 002, Section 5) followed under the cascade controllers.

The design and its margins come from bench/gantry_drive_design.py (docs/gantry.md, "Drives and
their tuning"); these tests hold the shipped file to them. ~10 s.
"""
from __future__ import annotations

import importlib.util
import math
from pathlib import Path

import numpy as np
import pytest

from feed_axis_sim.params import load_parameter_file, parse_run_config, set_by_name
from feed_axis_sim.sim.machines import build_machine
from feed_axis_sim.sim.schedule import run_batch

ROOT = Path(__file__).resolve().parents[2]
CFG = ROOT / "config" / "gantry.yaml"

_spec = importlib.util.spec_from_file_location("gantry_drive_design", ROOT / "bench" / "gantry_drive_design.py")
D = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(D)

#: B23MACH catalogue (config/servo_axis.yaml): R, L (upper bound), k_T, k_e, J_m, peak current
B23MACH = {"R": 0.9, "L": 2.5e-4, "k_T": 0.506, "k_e": 0.506, "J_motor": 2.3e-3, "i_max": 100.0}
FE_LIMIT = 40e-6      # [m] following error stated for the paper's motion (measured ~25 um per axis)


@pytest.fixture(scope="module")
def cfg():
    return D.load_config(CFG)


@pytest.fixture(scope="module")
def plant(cfg):
    return D.make_plant(cfg)


def _run(moving: str):
    m = set_by_name(load_parameter_file(CFG), "setpoint.moving", moving)
    machine = build_machine(parse_run_config(m, str(CFG)))
    res = run_batch(machine)
    return machine, res


@pytest.fixture(scope="module")
def xyz_run():
    return _run("xyz")


def test_drive_data_are_the_catalogue_motor_per_motor(cfg):
    # X and Z: one B23MACH each; Y: two on the same voltage (parallel armatures) as one drive
    for axis, n in (("x", 1), ("y", 2), ("z", 1)):
        d = getattr(cfg.drives, axis)
        assert d.R * n == pytest.approx(B23MACH["R"]) and d.L * n == pytest.approx(B23MACH["L"])
        assert d.k_T == pytest.approx(B23MACH["k_T"]) and d.k_e == pytest.approx(B23MACH["k_e"])
        assert d.J_motor == pytest.approx(n * B23MACH["J_motor"])
        assert d.i_max == pytest.approx(n * B23MACH["i_max"])
        # SI k_T = k_e: the armature neither makes nor loses energy (the earlier Y data had 3.2 / 1.6)
        assert d.k_T == pytest.approx(d.k_e)
        # armature time constant short against the 1 ms control period (voltage-output loop)
        assert d.L / d.R < 0.3 * D.T_CTRL
        assert d.controller.k_FF == 1.0 and 2000.0 <= d.controller.kv_per_min <= 3000.0
        assert d.controller.V_max <= D.V_BUS


def test_catalogue_limits_hold_on_the_papers_motion(cfg, plant):
    # quasi-static sizing at 4.5 m/s^2 and 18 m/min, and the small-signal run of the motion
    run = D.linear_run(plant, D.gain_arrays(cfg.drives), D.paper_reference("xyz"))
    cat = D.catalogue_check(cfg.drives, run)
    for axis, c in cat.items():
        assert c["T_peak_sizing_Nm"] < D.MOTOR_LIMITS["T_peak"] / 1.5, axis      # >= 1.5x peak torque margin
        assert c["T_peak_run_Nm"] < D.MOTOR_LIMITS["T_peak"] / 1.5, axis
        assert c["speed_rpm"] < D.MOTOR_LIMITS["n_rated_rpm"], axis              # below rated speed
        assert c["V_sizing_V"] < 0.75 * D.V_BUS, axis
        assert c["i_max_ok"], axis
    assert cat["y"]["motors"] == 2


def _structure_zeta_min(cfg) -> float:
    """Least modal damping ratio of the structure alone (axes held) at the design bin."""
    from feed_axis_sim.analysis.gantry_modal import modal_damping
    return float(np.min(modal_damping(cfg.plant, (0.4, 0.0, 0.275))[1]))


def test_closed_loop_eigenvalues_have_the_design_margins(cfg, plant):
    # plant.damping is the paper's light damping (first modes 0.003-0.005, docs/gantry.md): the
    # structure's own modes sit close to the unit circle at 1 kHz (|z| = exp(-zeta w T) = 0.999),
    # so the margins are stated against the structure's own damping, as the bench's verdict is
    m = D.margins(plant)
    assert m["radius"] < 1.0                            # all 48 eigenvalues, 7 bins
    assert m["zeta_min"] >= _structure_zeta_min(cfg)    # no mode less damped than the structure itself
    assert m["radius_gain_x2"] < 1.0                    # gain margin 2 on the velocity loops
    assert m["radius_kv_range"] < 1.0                   # kv 625 .. 6025 1/min


def test_soft_motors_with_weak_velocity_loops_fail_the_design_check(cfg):
    # 6 mH / k_T 1.6 motors with k_p 0.8, k_i 40 (x, z): the design check must refuse them
    import dataclasses
    soft = {"x": dict(R=0.9, L=0.006, k_T=1.6, k_e=1.6, J_motor=0.0015, J_screw=0.0012, p=0.010),
           "y": dict(R=0.45, L=0.003, k_T=3.2, k_e=1.6, J_motor=0.0030, J_screw=0.0030, p=0.016),
           "z": dict(R=0.9, L=0.006, k_T=1.6, k_e=1.6, J_motor=0.0015, J_screw=0.0010, p=0.010)}
    gains = {"x": (0.8, 40.0), "y": (2.0, 100.0), "z": (0.8, 40.0)}
    drives = cfg.drives
    for a in "xyz":
        d = getattr(drives, a)
        ctrl = dataclasses.replace(d.controller, kv_per_min=2000.0, k_p=gains[a][0], k_i=gains[a][1])
        drives = dataclasses.replace(drives, **{a: dataclasses.replace(d, **soft[a], controller=ctrl)})
    m = D.margins(D.make_plant(cfg, drives))
    assert not D.acceptable(m)


def test_papers_motion_is_followed_without_saturation(cfg, plant, xyz_run):
    machine, res = xyz_run
    sp = np.array([s.position for s in res.records["setpoint"]])
    st = res.records["state"]
    fb = np.array([s.axis_position for s in st])
    fe = sp - fb
    peak = np.abs(fe).max(axis=0)
    assert np.all(peak < FE_LIMIT), peak
    assert np.all(peak > 5e-6)                       # the axes do move and lag (not a vacuous check)
    assert np.all(np.abs(fe[-1]) < 2e-6)             # settled at the end
    cmd = res.records["command"]
    assert sum(bool(c.saturated) for c in cmd) == 0  # neither V_max nor the current-limit window
    V = np.array([c.voltage for c in cmd])
    i = np.array([s.motor_current for s in st])
    for j, a in enumerate("xyz"):
        d = cfg.drives.axis(j)
        assert np.abs(V[:, j]).max() < 0.75 * d.controller.V_max
        assert np.abs(i[:, j]).max() < 0.75 * d.i_max
    # the small-signal model the gains were designed on predicts the full model's error
    lin = D.linear_run(plant, D.gain_arrays(cfg.drives), D.paper_reference("xyz"))
    np.testing.assert_allclose(np.abs(lin["fe"]).max(axis=0), peak, rtol=0.1)


def test_structural_tcp_deviation_keeps_its_kind(xyz_run):
    # the drives follow closely; the TCP's structural part stays that of the structure (docs/gantry.md,
    # "Drives", measured 18.9 / 19.9 / 63.7 um): in X the ram's X joint under +-4.5 m/s^2 (9.5 um each way
    # quasi-static, 19 um peak to peak), in Y the Z move's coupling (Z -> Y, dynamic part 23.3 um prescribed),
    # in Z the Z axis' own deflection with the Y move's nodding (Y -> Z 26.2 um prescribed)
    _, res = xyz_run
    dev = np.array([d.structural_part for d in res.records["tcp_deviation"]])
    p2p = dev.max(axis=0) - dev.min(axis=0)
    assert 12e-6 < p2p[0] < 30e-6 and 10e-6 < p2p[1] < 40e-6 and 40e-6 < p2p[2] < 100e-6, p2p
    fol = np.array([d.following_part for d in res.records["tcp_deviation"]])
    assert np.abs(fol).max() < FE_LIMIT * math.sqrt(3)   # following part now below the structural one
    assert np.abs(fol).max() < 0.5 * p2p.max()


def test_single_axis_move_leaves_the_others_held():
    _, res = _run("x")
    sp = np.array([s.position for s in res.records["setpoint"]])
    fb = np.array([s.axis_position for s in res.records["state"]])
    fe = np.abs(sp - fb).max(axis=0)
    assert fe[0] < FE_LIMIT and fe[1] < 1e-6 and fe[2] < 1e-6, fe
