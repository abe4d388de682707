"""The gantry's Pareto front between Table 2 and the coupling criterion (docs/gantry.md, "One parameter set").

    OPENBLAS_NUM_THREADS=1 .venv/bin/python bench/gantry_pareto.py search OUT.jsonl --base knee \\
        --weights 0.3 1 3 --seed 1 [--recalibrate] [--x-targets]
    .venv/bin/python bench/gantry_pareto.py evaluate OUT.jsonl --sets shipped knee table2_end
    .venv/bin/python bench/gantry_pareto.py front OUT.jsonl [MORE.jsonl ...] --plot docs/figures/gantry_pareto.png

``search``: one differential-evolution identification (:func:`identify_gantry`) per weight, from
the base set's values (in the first population), each set then confirmed by the full coupling
study at the five corners (:func:`coupling_corners`, :func:`coupling_criterion`); one JSON line per
set (values, Table 2 rows, criterion rows, the largest Table 2 error and the coupling error).
``--recalibrate`` sets the dynamic ratios of the coupling targets from the base set's own full
study at x0 = 400 mm, ζ = 0.003 (full / quasi-static); ``--x-targets`` adds X -> Z and Z -> X to
the targets (paper 3.0 / 2.5 µm). ``evaluate`` confirms named sets without a search. ``front``
prints the table of every set and the front with its ends and its knee (:func:`pareto_front`).
A DE run costs 3-8 min and a confirmation 2-4 min on the shared 2-core machine.
"""
from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "test" / "models"))


def _named_sets() -> dict[str, dict[str, float]]:
    from test_gantry import KNEE_SET, TABLE2_END_SET   # the sets the tests pin
    return {"knee": dict(KNEE_SET), "table2_end": dict(TABLE2_END_SET), "shipped": {}}


def _plant(config: str, name: str) -> Any:
    from feed_axis_sim.analysis.gantry_identify import with_values
    from feed_axis_sim.params import load_parameter_file
    from feed_axis_sim.sim.gantry_config import GantryConfig
    p = GantryConfig.from_mapping(load_parameter_file(config)).plant
    return with_values(p, _named_sets()[name])


def _order2_mid_max(rows: list[dict[str, Any]]) -> bool:
    """Order 2 highest at mid-stroke as in Table 2: above 1.05 x its value at z = 0 and 550 mm."""
    f2 = {r["z_mm"]: r["model_hz"] for r in rows if r["order"] == 2}
    return bool(f2[275.0] > 1.05 * f2[0.0] and f2[275.0] > 1.05 * f2[550.0])


def confirm(p: Any, label: str, extra: dict[str, Any]) -> dict[str, Any]:
    """The set's Table 2 by tracked branch and its full coupling criterion, as one record."""
    from feed_axis_sim.analysis.gantry_coupling import coupling_corners, coupling_criterion
    from feed_axis_sim.analysis.gantry_identify import IDENTIFIED_PARAMETERS, coupling_estimate, get_value
    from feed_axis_sim.analysis.gantry_table2 import table2_residuals
    t0 = time.perf_counter()
    rows = table2_residuals(p)
    corners = coupling_corners(p)
    crit = coupling_criterion(corners)
    return {"label": label, **extra,
            "values": {n: get_value(p, n) for n, *_ in IDENTIFIED_PARAMETERS},
            "table2_pct": max(abs(r["residual_pct"]) for r in rows),
            "order2_mid_max": _order2_mid_max(rows),
            "coupling_violation": max(r["violation"] for r in crit),
            "checks_not_met": [r["check"] for r in crit if not r["met"]],
            "estimate_um": coupling_estimate(p),
            "table2": [{k: v for k, v in r.items()} for r in rows],
            "criterion": [{**r, "at": list(r["at"]), "band": list(r["band"])} for r in crit],
            "corners": {f"{x0:g},{z:g}": {r.moving: r.dev_um for r in res.rows} for (x0, z), res in corners.items()},
            "confirm_s": time.perf_counter() - t0}


def _targets(p: Any, recalibrate: bool, x_targets: bool) -> dict[tuple[str, str], tuple[tuple[float, float], float]]:
    from feed_axis_sim.analysis.gantry_coupling import gantry_coupling
    from feed_axis_sim.analysis.gantry_identify import COUPLING_TARGETS, coupling_deflection
    tg = dict(COUPLING_TARGETS)
    if x_targets:
        # the small X pairs: the paper's 3.0 / 2.5 µm, estimate bands inside the 0.8-9 µm acceptance
        tg[("x", "z")] = ((1.5, 5.0), 1.0)
        tg[("z", "x")] = ((1.5, 5.0), 1.0)
    if recalibrate:
        full = {r.moving: r.dev_um for r in gantry_coupling(p, moves=tuple({mv for mv, _ in tg}), h=2e-3).rows}
        qs = coupling_deflection(p)
        tg = {(mv, c): (band, full[mv][c] / float(qs[mv]["xyz".index(c)])) for (mv, c), (band, _) in tg.items()}
    return tg


def search(a: argparse.Namespace) -> None:
    from feed_axis_sim.analysis.gantry_identify import identify_gantry
    p0 = _plant(a.config, a.base)
    tg = _targets(p0, a.recalibrate, a.x_targets)
    print("targets (band um, dynamic ratio):", {f"{k[0]}->{k[1]}": v for k, v in tg.items()}, flush=True)
    for w in a.weights:
        t0 = time.perf_counter()
        fit = identify_gantry(p0, seed=a.seed, coupling_weight=w, coupling_bands=a.bands, targets=tg,
                              maxiter=a.maxiter, popsize=a.popsize)
        de_s = time.perf_counter() - t0
        rec = confirm(fit.params, f"w {w:g}, {'bands' if a.bands else 'paper'}, seed {a.seed}, base {a.base}"
                      + (", recalibrated" if a.recalibrate else "") + (", X targets" if a.x_targets else ""),
                      {"weight": w, "seed": a.seed, "base": a.base, "bands": a.bands, "recalibrate": a.recalibrate,
                       "x_targets": a.x_targets, "objective": fit.objective, "de_s": de_s,
                       "maxiter": a.maxiter, "popsize": a.popsize,
                       "targets": {f"{k[0]}->{k[1]}": [list(b), r] for k, (b, r) in tg.items()}})
        with open(a.out, "a") as fh:
            fh.write(json.dumps(rec) + "\n")
        print(f"{rec['label']}: Table 2 {rec['table2_pct']:.2f} %, coupling error {rec['coupling_violation']:.3f}, "
              f"not met {rec['checks_not_met']} (DE {de_s:.0f} s, confirm {rec['confirm_s']:.0f} s)", flush=True)


def evaluate(a: argparse.Namespace) -> None:
    for name in a.sets:
        rec = confirm(_plant(a.config, name), name, {"base": name})
        with open(a.out, "a") as fh:
            fh.write(json.dumps(rec) + "\n")
        print(f"{name}: Table 2 {rec['table2_pct']:.2f} %, coupling error {rec['coupling_violation']:.3f}, "
              f"not met {rec['checks_not_met']}", flush=True)


def front(a: argparse.Namespace) -> None:
    from feed_axis_sim.analysis.gantry_pareto import pareto_front
    from feed_axis_sim.analysis.gantry_plots import plot_pareto
    pts = [json.loads(line) for f in a.files for line in open(f) if line.strip()]
    for p in pts:
        p["order2_mid_max"] = _order2_mid_max(p["table2"])
    # a search that came back to a set already listed is the same point: listed once
    pts = [p for i, p in enumerate(pts) if not any(
        all(math.isclose(q["values"][k], v, rel_tol=1e-6) for k, v in p["values"].items()) for q in pts[:i])]
    fr, knee = pareto_front(pts)
    both = [p for p in pts if p["table2_pct"] <= 5.5 and p["order2_mid_max"] and p["coupling_violation"] == 0.0]
    print("| set | largest Table 2 error | order 2 highest mid-stroke | coupling error | checks not met | on front |")
    print("|---|---|---|---|---|---|")
    for p in sorted(pts, key=lambda p: p["table2_pct"]):
        tag = ("knee" if p is knee else "yes") if p in fr else ""
        print(f"| {p['label']} | {p['table2_pct']:.2f} % | {'yes' if p['order2_mid_max'] else 'no'} | "
              f"{p['coupling_violation']:.3f} | {', '.join(p['checks_not_met']) or '-'} | {tag} |")
    print(f"sets meeting both: {[p['label'] for p in both] or 'none'}")
    print(f"front ends: {fr[0]['label']} / {fr[-1]['label']}; knee: {knee['label']}")
    print("knee values:", json.dumps({k: float(f"{v:.6g}") for k, v in knee["values"].items()}))
    if a.plot:
        plot_pareto(pts, a.plot)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    s = sub.add_parser("search")
    s.add_argument("out")
    s.add_argument("--base", default="knee", choices=("knee", "table2_end", "shipped"))
    s.add_argument("--weights", type=float, nargs="+", default=[1.0])
    s.add_argument("--seed", type=int, default=1)
    s.add_argument("--maxiter", type=int, default=40)
    s.add_argument("--popsize", type=int, default=10)
    s.add_argument("--bands", action="store_true")
    s.add_argument("--recalibrate", action="store_true")
    s.add_argument("--x-targets", action="store_true")
    e = sub.add_parser("evaluate")
    e.add_argument("out")
    e.add_argument("--sets", nargs="+", default=["shipped", "knee", "table2_end"])
    f = sub.add_parser("front")
    f.add_argument("files", nargs="+")
    f.add_argument("--plot")
    for q in (s, e):
        q.add_argument("--config", default=str(ROOT / "config" / "gantry.yaml"))
    a = ap.parse_args()
    {"search": search, "evaluate": evaluate, "front": front}[a.cmd](a)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
