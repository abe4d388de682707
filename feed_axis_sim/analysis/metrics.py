"""The headline metrics of a run (the summary of ``simulate`` and ``launch``, a ``--run``
sweep's columns), derived in one place from the streaming analysis's result.

A batch run's records and a recorded bag go through the same analysis
(:func:`~feed_axis_sim.analysis.analyzer.analyze_records`,
:func:`~feed_axis_sim.analysis.analyzer.analyze_run`), so the metrics of a bag equal those
of the batch run of the same configuration.
"""
from __future__ import annotations

from typing import Any, Mapping, Sequence


__all__ = ["run_metrics", "record_metrics", "batch_metrics", "RUN_METRIC_KEYS"]

#: the keys :func:`run_metrics` can return besides ``samples`` (per axis where a list)
RUN_METRIC_KEYS = ("following_error_peak_m", "following_error_rms_m", "following_error_final_m",
                   "energy_motoring_J", "torque_peak_Nm", "torque_rms_Nm", "current_peak_A", "sim_time_s",
                   "saturated_ticks", "alarm_ticks", "tcp_deviation_peak_m", "tcp_deviation_rms_m",
                   "tcp_deviation_p2p_m", "tolerance_breaches")


def run_metrics(result: Mapping[str, Any]) -> dict[str, Any]:
    """Following error, TCP deviation, energy (motoring only), torque and current of a run.

    Parameters
    ----------
    result : mapping
        The result of :func:`~feed_axis_sim.analysis.analyzer.analyze_run` or
        :func:`~feed_axis_sim.analysis.analyzer.analyze_records`.

    Returns
    -------
    dict
        ``samples`` (per stream) and, where the run has them, the keys of
        :data:`RUN_METRIC_KEYS`: following error (setpoint held at the state's tick minus
        the feedback) peak / RMS / final per axis [m], motoring energy [J] (intervals with
        V i > 0 only, as the servo paper counts it), torque peak / RMS [N m] and current
        peak [A] per motor, simulated time [s], saturated and alarm ticks (commands), TCP
        deviation peak / RMS / peak-to-peak per x, y, z [m] and tolerance breaches.
    """
    fe, dev, drive = result["following_error"], result.get("tcp_deviation"), result["drive"]
    out: dict[str, Any] = {"samples": dict(result["samples"])}
    if fe["peak_m"]:
        out.update(following_error_peak_m=fe["peak_m"], following_error_rms_m=fe["rms_m"],
                   following_error_final_m=fe["final_m"])
    if result["samples"].get("state"):
        out.update(energy_motoring_J=result["energy"]["motoring_J"], torque_peak_Nm=drive["torque_peak_Nm"],
                   torque_rms_Nm=drive["torque_rms_Nm"], current_peak_A=drive["current_peak_A"],
                   sim_time_s=result["sim_time_s"])
    if drive.get("saturated_fraction") is not None:
        out.update(saturated_ticks=drive["saturated_ticks"], alarm_ticks=drive["alarm_ticks"])
    if dev:
        out.update(tcp_deviation_peak_m=dev["peak_m"], tcp_deviation_rms_m=dev["rms_m"],
                   tcp_deviation_p2p_m=dev["p2p_m"], tolerance_breaches=dev["breaches"])
    return out


def record_metrics(records: Mapping[str, Sequence[Any]], cfg: Any) -> dict[str, Any]:
    """:func:`run_metrics` of a batch run: ``records`` of ``simulate(cfg)`` (topic -> records)."""
    from feed_axis_sim.analysis.analyzer import analyze_records
    return run_metrics(analyze_records(records, cfg).result)


def batch_metrics(res: Any, cfg: Any) -> dict[str, Any]:
    """:func:`run_metrics` of ``simulate(cfg)``'s result: over the compiled loop's columns where
    it ran (the same analysis, no record built), else over its records."""
    if getattr(res, "batch", None) is None:
        return record_metrics(res.records, cfg)
    from feed_axis_sim.analysis.analyzer import TopicColumns, analyze_columns
    cols = {t: TopicColumns(**c) for t, c in res.batch.columns().items()}
    return run_metrics(analyze_columns(cols, cfg).result)
