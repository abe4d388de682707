"""The gantry's compiled plant step (models/gantry_step.py): what its bin table holds never
changes a number, ``advance`` is its steps with the plant's energy, the TCP kinematics are
the structure's, and a diverging state is refused."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from feed_axis_sim.models.base import DivergenceError
from feed_axis_sim.models.gantry_plant import GantryPlant
from feed_axis_sim.models.gantry_step import GantryBinTable
from feed_axis_sim.params import load_parameter_file
from feed_axis_sim.sim.gantry_config import GantryConfig

CFG = Path(__file__).resolve().parents[2] / "config" / "gantry.yaml"
H = 1e-3


@pytest.fixture(scope="module")
def cfg() -> GantryConfig:
    return GantryConfig.from_mapping(load_parameter_file(CFG))


def _voltages(k: int) -> np.ndarray:
    """Voltages that drive X and Z across several bins of position and acceleration in 0.2 s."""
    return np.array([60.0 * np.sin(0.02 * k), 5.0 * np.cos(0.05 * k), 40.0 * np.sin(0.03 * k + 1.0)])


def _run(plant: GantryPlant, n: int) -> np.ndarray:
    x = plant.initial_state()
    out = [x]
    for k in range(n):
        x = plant.step(x, _voltages(k), H)
        out.append(x)
    return np.array(out)


def test_a_full_bin_table_refilled_gives_the_same_numbers(cfg):
    roomy = GantryPlant(cfg.plant, cfg.drives)
    tight = GantryPlant(cfg.plant, cfg.drives)
    tight._tables[H] = GantryBinTable(capacity=2, max_slots=2)       # cleared every third bin
    a, b = _run(roomy, 200), _run(tight, 200)
    assert roomy.bin_table(H).count > 2                                # the run crossed bins
    assert np.array_equal(a, b)


def test_advance_is_its_steps_with_the_trapezoidal_motoring_energy(cfg):
    plant = GantryPlant(cfg.plant, cfg.drives)
    x = _run(plant, 120)[-1]
    u = np.array([80.0, -30.0, 50.0])
    x_adv, e = plant.advance(x, u, H, 5)
    xs = [x]
    for _ in range(5):
        xs.append(plant.step(xs[-1], u, H))
    assert np.array_equal(x_adv, xs[-1])
    p = np.maximum(u * np.array([s[42:45] for s in xs]), 0.0)
    np.testing.assert_allclose(e, 0.5 * H * (p[:-1] + p[1:]).sum(axis=0), rtol=1e-13, atol=0.0)


def test_tcp_parts_are_the_structures_kinematics(cfg):
    plant = GantryPlant(cfg.plant, cfg.drives)
    rng = np.random.default_rng(5)
    x = plant.initial_state()
    x[0:3] = (0.31, -0.2, 0.17)
    x[3:21] = rng.normal(size=18) * 1e-5
    g_cmd = np.array([0.3, -0.21, 0.18])
    nominal, actual, following = plant.tcp_parts(x, g_cmd)
    S = plant.S
    np.testing.assert_allclose(nominal, S.tcp_nominal(g_cmd), rtol=1e-15, atol=1e-15)
    np.testing.assert_allclose(actual, S.tcp_nominal(x[0:3]) + S.A(3, x[0:3]) @ x[3:21], rtol=1e-14, atol=1e-15)
    np.testing.assert_allclose(following, S.tcp_nominal(x[0:3]) - S.tcp_nominal(g_cmd), rtol=1e-14, atol=1e-15)


def test_a_state_beyond_the_speed_envelope_is_refused(cfg):
    plant = GantryPlant(cfg.plant, cfg.drives)
    x = plant.initial_state()
    x[21] = 150.0                                   # [m/s] beyond the 100 m/s envelope
    with pytest.raises(DivergenceError, match="axis speeds"):
        plant.step(x, np.zeros(3), H)
    x[21] = np.nan
    with pytest.raises(DivergenceError):
        plant.step(x, np.zeros(3), H)
