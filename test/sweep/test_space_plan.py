"""The variants of a sweep and their validation before anything runs (no Dask here)."""
from __future__ import annotations

import itertools

import pytest

from feed_axis_sim.params import ParameterError, load_run_config
from feed_axis_sim.sweep.plan import MAX_CHUNK, SweepPlan, chunk_sizes
from feed_axis_sim.sweep.space import parse_grid, parse_random
from sweep_helpers import CONFIG


@pytest.fixture(scope="module")
def cfg():
    return load_run_config(CONFIG)


def test_grid_range_includes_its_end_and_lists_keep_their_order():
    assert parse_grid("a.b=625:6025:300").values[-1] == 6025
    assert parse_grid("a.b=0.1:0.3:0.1").values == pytest.approx((0.1, 0.2, 0.3))
    assert parse_grid("a.b=3,1,2").values == (3, 1, 2)
    assert parse_grid("plant.friction.model=stribeck,none").values == ("stribeck", "none")
    for bad in ("a.b", "a.b=1:2", "a.b=2:1:1", "a.b=1:2:0", "a.b=1:x:1"):
        with pytest.raises(ParameterError):
            parse_grid(bad)


def test_random_axes_parse_and_refuse_with_the_reason():
    a = parse_random("plant.friction.T_c=uniform(-20%,20%)")
    assert a.relative and a.args == (-0.2, 0.2)
    assert parse_random("x.y=choice(1,2,3)").args == (1, 2, 3)
    for bad, why in (("x.y=gauss(0,1)", "expected one of"), ("x.y=uniform(1)", "takes 2"),
                     ("x.y=uniform(1%,2)", "in %"), ("x.y=uniform(2,1)", "a <= b"),
                     ("x.y=loguniform(0,1)", "0 < a")):
        with pytest.raises(ParameterError, match=why):
            parse_random(bad)


def test_variants_are_the_grid_crossed_with_the_same_seeded_draws(cfg):
    p = SweepPlan.make(cfg, None, ["controller.kv_per_min=1000,2000"],
                       ["plant.friction.T_c=uniform(-20%,20%)"], 3, 7)
    v = p.variants()
    assert len(p) == len(v) == 6
    assert [x["controller.kv_per_min"] for _, x in v] == [1000.0] * 3 + [2000.0] * 3
    tc = [x["plant.friction.T_c"] for _, x in v]
    assert tc[:3] == tc[3:]                                   # common random numbers
    assert all(0.8 * 0.8 <= t <= 1.2 * 0.8 for t in tc)       # the file's T_c is 0.8 N m
    again = SweepPlan.make(cfg, None, ["controller.kv_per_min=1000,2000"],
                           ["plant.friction.T_c=uniform(-20%,20%)"], 3, 7)
    assert again.variants() == v
    other = SweepPlan.make(cfg, None, ["controller.kv_per_min=1000,2000"],
                           ["plant.friction.T_c=uniform(-20%,20%)"], 3, 8)
    assert other.variants() != v
    assert SweepPlan.make(cfg, None, [], ["plant.friction.T_c=normal(0.8,0.01)"], 4, None).space.seed is not None


def test_values_are_checked_by_the_schema_before_anything_runs(cfg):
    with pytest.raises(ParameterError, match="did you mean 'controller.kv_per_min'"):
        SweepPlan.make(cfg, None, ["controller.kv_per_mn=1000"], [], None, None)
    with pytest.raises(ParameterError, match="plant.screw.m_S.*must be > 0"):
        SweepPlan.make(cfg, None, ["plant.screw.m_S=100,0"], [], None, None)
    with pytest.raises(ParameterError, match="rates.plant_substeps.*integer"):
        SweepPlan.make(cfg, None, ["rates.plant_substeps=1.5"], [], None, None)
    with pytest.raises(ParameterError, match="must be one of"):
        SweepPlan.make(cfg, None, ["plant.friction.model=stribek"], [], None, None)
    with pytest.raises(ParameterError, match="unknown study"):
        SweepPlan.make(cfg, "servo-kv-swep", ["controller.kv_per_min=1000"], [], None, None)
    with pytest.raises(ParameterError, match="is for a gantry file"):
        SweepPlan.make(cfg, "gantry-modes", ["controller.kv_per_min=1000"], [], None, None)
    with pytest.raises(ParameterError, match="unknown metric"):
        SweepPlan.make(cfg, None, ["controller.kv_per_min=1000"], [], None, None, ["peak_error"])
    with pytest.raises(ParameterError, match="--samples"):
        SweepPlan.make(cfg, None, [], ["plant.friction.T_c=uniform(0.7,0.9)"], None, None)
    with pytest.raises(ParameterError, match="more than one"):
        SweepPlan.make(cfg, None, ["controller.k_p=5,6", "controller.k_p=7"], [], None, None)


def test_cross_field_rules_refuse_the_variant_with_its_values(cfg):
    # the travel limit beyond the screw's stroke passes the schema and fails the machine's rule
    p = SweepPlan.make(cfg, None, ["limits.travel_max=0.8,0.9"], [], None, None)
    with pytest.raises(ParameterError, match=r"variant 1 \(limits.travel_max=0.9\) is refused: .*stroke"):
        p.check(p.variants())


def test_the_cli_refuses_a_bad_value_with_exit_2_and_one_line(capsys, tmp_path):
    from feed_axis_sim.cli import main
    rc = main(["sweep", CONFIG, "--run", "--grid", "plant.screw.m_S=-1", "--out", str(tmp_path / "s")])
    err = capsys.readouterr().err
    assert rc == 2 and err.count("\n") == 1 and "plant.screw.m_S" in err
    assert not (tmp_path / "s").exists()                      # nothing written, nothing run
    rc = main(["sweep", CONFIG, "--run", "--grid", "limits.travel_max=0.8,0.9", "--out", str(tmp_path / "x")])
    err = capsys.readouterr().err
    assert rc == 2 and "variant 1 (limits.travel_max=0.9) is refused" in err and "stroke" in err
    assert not (tmp_path / "x").exists()


def test_chunks_and_kv_groups(cfg):
    assert chunk_sizes(10, 2) == [3, 2, 2, 1, 1, 1] and chunk_sizes(1, 8) == [1] and chunk_sizes(0, 2) == []
    big = chunk_sizes(100000, 2)
    assert sum(big) == 100000 and max(big) == MAX_CHUNK and big == sorted(big, reverse=True)
    # the tasks shrink to the end: none holds more than a quarter of what is left for two workers
    sizes = chunk_sizes(960, 2)
    left = [960 - done for done in itertools.accumulate([0, *sizes[:-1]])]
    assert all(k <= -(-n // 4) for k, n in zip(sizes, left)) and sizes[-1] == 1 and sum(sizes) == 960
    p = SweepPlan.make(cfg, "servo-kv-sweep", ["plant.screw.m_S=100,150", "controller.kv_per_min=1000:3000:500"],
                       [], None, None)
    assert p.kind == "kv"
    jobs = p.jobs(p.variants(), 2)
    assert [len(j.variants) for j in jobs] == [5, 5]          # one vectorised task per slide mass
    assert {v["plant.screw.m_S"] for _, v in jobs[1].variants} == {150.0}
    assert SweepPlan.make(cfg, "servo-kv-sweep", ["plant.screw.m_S=100,150"], [], None, None).kind == "study"
