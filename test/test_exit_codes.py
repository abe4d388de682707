"""One table of exit codes: the module, the README and docs/faults.md say the same, and the
launcher passes a node's own code on."""
from __future__ import annotations

import re
from pathlib import Path

from feed_axis_sim import exit_codes
from feed_axis_sim.launcher import LaunchError

ROOT = Path(__file__).resolve().parents[1]


def test_the_readme_and_the_faults_doc_list_the_modules_codes():
    readme = (ROOT / "README.md").read_text()
    line = re.search(r"Exit status: (.*?)\(", readme, re.S).group(1)
    assert {int(c) for c in re.findall(r"(\d+) [a-z]", line)} == set(exit_codes.MEANING)
    faults = (ROOT / "docs/faults.md").read_text()
    table = faults.split("## Exit status", 1)[1].split("##", 1)[0]
    assert {int(c) for c in re.findall(r"^\| (\d+) \|", table, re.M)} == set(exit_codes.MEANING)


def test_the_launcher_passes_a_nodes_parameter_bag_and_divergence_codes_on():
    assert [LaunchError("x", c).code for c in (2, 3, 4)] == [exit_codes.PARAMETER, exit_codes.BAG,
                                                             exit_codes.DIVERGED]
    assert [LaunchError("x", c).code for c in (1, -9, None, 5)] == [exit_codes.FAILED] * 4
