"""The servo studies' figures (matplotlib Agg), from the studies' result dicts."""
from __future__ import annotations

import os
from typing import Any, Sequence


from feed_axis_sim.analysis.servo_modal import LUMPED_SPRINGS, STIFFNESS_PARAMETERS
from feed_axis_sim.models.ballscrew_axis import DOF_NAMES, SPRING_NAMES

__all__ = ["plot_modal", "plot_support_stiffness", "plot_frf", "plot_kv_sweep"]


def _figure(nrows: int = 1, ncols: int = 1, **kw: Any) -> Any:
    """(figure, axes) of a matplotlib Agg grid."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt.subplots(nrows, ncols, **kw)


def _save(fig: Any, path: str) -> str:
    import matplotlib.pyplot as plt
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_modal(res: dict[str, Any], path: str) -> str:
    """Fig. 9 (bar chart of the first modal deformations) beside the first mode shape."""
    fig, (a, b) = _figure(1, 2, figsize=(10, 4))
    labels = [r"$\Delta^T_{12}$", r"$\Delta^T_{23}$", r"$\Delta^A_0$", r"$\Delta^A_{12}$", r"$\Delta^A_{23}$"]
    a.bar(labels, [res["modal_deformation"][n] for n in SPRING_NAMES], color="tab:blue")
    a.set_ylabel("modal deformation, normalised [-]\n(torsional as h·Δθ)")
    a.set_title(f"first mode {res['first_hz']:.1f} Hz, nut at x2 = {res['x2_m']:.2f} m (Fig. 9)")
    dof_labels = [r"$h\theta_1$", r"$h\theta_2$", r"$h\theta_3$", "$x_0$", "$x_2$", "$x_3$"]
    b.plot(range(6), [res["mode_shape"][n] for n in DOF_NAMES], "o-", color="tab:red")
    b.axhline(0.0, color="0.6", lw=0.8)
    b.set_xticks(range(6))
    b.set_xticklabels(dof_labels)
    b.set_ylabel("mode shape amplitude, normalised [-]")
    b.set_xlabel("degree of freedom (rotations as h·θ, m-equivalent)")
    b.set_title("first mode shape, eq. (20)")
    return _save(fig, path)


def plot_support_stiffness(res: dict[str, Any], path: str) -> str:
    """Fig. 10 (f1 vs k0A) and the same sweep for the other springs and parameters."""
    fig, (a, b, c) = _figure(1, 3, figsize=(15, 4.2))
    k0 = [r for r in res["rows"] if r["parameter"] == "k0A"]
    k_nom = res["nominal"]["k0A"]
    a.plot([r["scale"] * k_nom for r in k0], [r["first_hz"] for r in k0], "o-", color="tab:blue")
    a.set_xlabel(r"$k^A_0$ [N/m]")
    a.set_ylabel("first natural frequency [Hz]")
    a.set_title(r"f1 vs $k^A_0$, 0.5-1.5 x nominal (Fig. 10)")
    _plot_sweeps(b, res["rows"], LUMPED_SPRINGS, "stiffness / nominal [-]", "lumped springs of eq. (18)", 8)
    _plot_sweeps(c, res["rows"], STIFFNESS_PARAMETERS, "parameter / nominal [-]",
                 "stiffness parameters of config/servo_axis.yaml", 7)
    return _save(fig, path)


def _plot_sweeps(ax: Any, rows: list[dict[str, Any]], names: Sequence[str], xlabel: str, title: str,
                 legend_size: int) -> None:
    """f1 over the scale of each parameter in ``names``, one line each."""
    for name in names:
        rr = [r for r in rows if r["parameter"] == name]
        ax.plot([r["scale"] for r in rr], [r["first_hz"] for r in rr], "o-", ms=3, label=name)
    ax.set_xlabel(xlabel)
    ax.set_ylabel("first natural frequency [Hz]")
    ax.set_title(title)
    ax.legend(fontsize=legend_size)


def plot_frf(res: dict[str, Any], path: str) -> str:
    """Fig. 7: magnitude and phase of the measured-in-simulation FRF over the analytic one,
    and the coherence."""
    fig, (a, b, c) = _figure(3, 1, figsize=(8, 9), sharex=True)
    f = res["freq_hz"]
    a.semilogx(f, res["magnitude_db"], color="tab:blue", lw=1.0, label="simulated measurement (H1)")
    a.semilogx(f, res["analytic_magnitude_db"], "k--", lw=1.2, label="analytic, linearised, no friction")
    a.semilogx(f, res["slide_magnitude_db"], color="tab:orange", lw=0.8, alpha=0.8, label="slide x3 (H1)")
    a.axvline(res["first_hz"], color="tab:red", lw=0.8, ls=":", label=f"f1 = {res['first_hz']:.0f} Hz")
    a.set_ylabel("magnitude [dB]")
    a.set_title("position-loop reference FRF, ±0.01 mm PRBS at mid-stroke (Fig. 7)")
    a.legend(fontsize=8)
    b.semilogx(f, res["phase_deg"], color="tab:blue", lw=1.0)
    b.semilogx(f, res["analytic_phase_deg"], "k--", lw=1.2)
    b.set_ylabel("phase [deg]")
    c.semilogx(f, res["coherence"], color="tab:green", lw=1.0)
    c.set_ylabel("coherence [-]")
    c.set_xlabel("frequency [Hz]")
    c.set_ylim(0, 1.05)
    c.set_xlim(f[0], 0.9 * f[-1])
    return _save(fig, path)


def plot_kv_sweep(res: dict[str, Any], path: str) -> str:
    """Fig. 11 (energy, error, τ vs kv) and C(kv), this model beside Table 1."""
    fig, axes = _figure(2, 2, figsize=(11, 7), sharex=True)
    kv = [r["kv_per_min"] for r in res["rows"]]
    kvp = [r["kv_per_min"] for r in res["paper_rows"]]
    for ax, key, ylabel in ((axes[0, 0], "energy_kj", "energy per cycle [kJ]"),
                            (axes[0, 1], "error_um", "static position error [µm]"),
                            (axes[1, 0], "tau_s", "response time τ [s]"),
                            (axes[1, 1], "cost", "cost C, eq. (22) [-]")):
        ax.plot(kv, [r[key] for r in res["rows"]], "o-", color="tab:blue", label="this model")
        # energy and τ of the paper's (unknown, longer) cycle on their own axis, so that the
        # model's variation stays visible
        twin = ax.twinx() if key in ("energy_kj", "tau_s") else ax
        twin.plot(kvp, [r[key] for r in res["paper_rows"]], "s--", color="0.5", ms=4, label="paper, Table 1")
        ax.set_ylabel(ylabel + (" (model)" if twin is not ax else ""), color="tab:blue" if twin is not ax else "k")
        if twin is not ax:
            twin.set_ylabel(ylabel + " (Table 1)", color="0.4")
        ax.grid(alpha=0.3)
    axes[1, 1].axvline(res["optimal_kv_per_min"], color="tab:blue", lw=0.8, ls=":")
    axes[1, 1].axvline(res["paper_optimal_kv_per_min"], color="0.5", lw=0.8, ls=":")
    axes[0, 1].legend(fontsize=8)
    for ax in axes[1]:
        ax.set_xlabel(r"$k_v$ [1/min]")
    fig.suptitle("kv sweep on the reference cycle (Fig. 11, Table 1)")
    return _save(fig, path)


#: name -> study(cfg, plot_dir) -> JSON-able dict
