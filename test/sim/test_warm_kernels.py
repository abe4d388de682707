"""The kernel warm-up that ``make setup`` runs: every shipped file and its realtime profile
through the compiled loop and the per-tick stages, so no first run compiles."""
from __future__ import annotations

from pathlib import Path

from feed_axis_sim.sim.warm_kernels import main, warm

CONFIG = Path(__file__).resolve().parents[2] / "config"


def test_the_warm_up_runs_a_file_and_its_realtime_profile():
    done = [source for source, _ in warm([CONFIG / "stepper_stage.yaml"])]
    assert done == [str(CONFIG / "stepper_stage.yaml"),
                    f"{CONFIG / 'stepper_stage.yaml'} + {CONFIG / 'realtime' / 'stepper_stage.yaml'}"]


def test_the_warm_up_without_a_file_says_how_to_call_it(capsys):
    assert main([]) == 2 and "usage" in capsys.readouterr().err
