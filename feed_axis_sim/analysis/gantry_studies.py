"""The gantry studies of seed paper 002, one module per concept, and their command line.

* :mod:`~feed_axis_sim.analysis.gantry_table2`: Table 2 by shape, each order one branch tracked by MAC;
* :mod:`~feed_axis_sim.analysis.gantry_modes`: the modes study (frequencies, TCP FRFs, Figs. 7-9);
* :mod:`~feed_axis_sim.analysis.gantry_coupling`: the coupling study (Figs. 10-11, 13) and its criterion;
* :mod:`~feed_axis_sim.analysis.gantry_identify`: the identification against both;
* :mod:`~feed_axis_sim.analysis.gantry_pareto`: the Pareto front of searched sets;
* :mod:`~feed_axis_sim.analysis.gantry_plots`: their figures.

This module re-exports their public names (the identification's callers import them from here)
and holds the command line:
``python -m feed_axis_sim.analysis.gantry_studies coupling|criterion|modes|identify [config/gantry.yaml]``
prints the full text reports (:func:`format_coupling`, :func:`format_criterion`, :func:`format_modes`,
:func:`format_identify`).
"""
from __future__ import annotations

from typing import Sequence

from feed_axis_sim.analysis.gantry_coupling import (COUPLING_BANDS_UM, COUPLING_CORNERS, COUPLING_UNREACHABLE,
                                                    COUPLING_WINDOWS_S, PAPER_COUPLING_UM, CouplingResult,
                                                    CouplingRow, coupling_corners, coupling_criterion,
                                                    coupling_verdict, format_coupling, format_criterion,
                                                    gantry_coupling)
from feed_axis_sim.analysis.gantry_identify import (COUPLING_TARGETS, IDENTIFIED_PARAMETERS, IdentifyResult,
                                                    coupling_cost, coupling_deflection, coupling_estimate,
                                                    format_identify, format_identify_rows, get_value,
                                                    identify_gantry, table2_cost, with_values)
from feed_axis_sim.analysis.gantry_modes import MODES_POSITIONS_MM, ModesResult, ModesRow, format_modes, gantry_modes
from feed_axis_sim.analysis.gantry_pareto import pareto_front
from feed_axis_sim.analysis.gantry_plots import (draw_gantry_figures, plot_coupling, plot_criterion, plot_modes,
                                                 plot_pareto, plot_table2)
from feed_axis_sim.analysis.gantry_table2 import (TABLE2_SHAPES, TRACK_Z_M, X_FAMILY, ModeBranches, ModeShapes,
                                                  mac_matrix, match_table2, mode_shapes, table2_residuals,
                                                  track_branches, unlisted_peaks)

__all__ = [
    "COUPLING_BANDS_UM", "COUPLING_CORNERS", "COUPLING_TARGETS", "COUPLING_UNREACHABLE", "COUPLING_WINDOWS_S",
    "IDENTIFIED_PARAMETERS", "MODES_POSITIONS_MM", "PAPER_COUPLING_UM", "TABLE2_SHAPES", "TRACK_Z_M", "X_FAMILY",
    "CouplingResult", "CouplingRow", "IdentifyResult", "ModeBranches", "ModeShapes", "ModesResult", "ModesRow",
    "coupling_corners", "coupling_cost", "coupling_criterion", "coupling_deflection", "coupling_estimate",
    "coupling_verdict", "draw_gantry_figures", "format_coupling", "format_criterion", "format_identify",
    "format_identify_rows", "format_modes", "gantry_coupling", "gantry_modes", "get_value", "identify_gantry",
    "mac_matrix", "match_table2", "mode_shapes", "pareto_front", "plot_coupling", "plot_criterion", "plot_modes",
    "plot_pareto", "plot_table2", "table2_cost", "table2_residuals", "track_branches", "unlisted_peaks",
    "with_values",
]




def _main(argv: Sequence[str] | None = None) -> int:
    import argparse

    from feed_axis_sim.sim.gantry_config import GantryConfig
    from feed_axis_sim.params import load_parameter_file
    ap = argparse.ArgumentParser(prog="python -m feed_axis_sim.analysis.gantry_studies",
                                 description="text reports of the gantry studies (seed paper 002)")
    ap.add_argument("study", choices=("coupling", "criterion", "modes", "identify"))
    ap.add_argument("config", nargs="?", default="config/gantry.yaml")
    ap.add_argument("--plot", help="write the study's figure to this path")
    a = ap.parse_args(argv)
    p = GantryConfig.from_mapping(load_parameter_file(a.config)).plant
    if a.study == "coupling":
        res = gantry_coupling(p)
        print(format_coupling(res))
        if a.plot:
            plot_coupling(res, a.plot)
    elif a.study == "modes":
        m = gantry_modes(p, positions_mm=MODES_POSITIONS_MM[:3])
        print(format_modes(m))
        if a.plot:
            plot_modes(m, a.plot)
    elif a.study == "criterion":
        corners = coupling_corners(p)
        print(format_criterion(coupling_criterion(corners)))
        if a.plot:
            plot_criterion(coupling_criterion(corners), a.plot)
    else:
        identify_gantry(p, verbose=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(_main())
