"""The analysis engine: a run's messages in time order, cut into column blocks per topic, and
the statistics of each block folded into the run's (following error, moves and settling,
energy, drive, TCP deviation, loss accounting). One engine for a bag, a batch run's records
and a compiled batch run's columns (:mod:`feed_axis_sim.analysis.analyzer` feeds it).
"""
from __future__ import annotations

import heapq
import json
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from feed_axis_sim.analysis.run_info import RunInfo
from feed_axis_sim.analysis.streaming import PLOT_POINTS, Decimator, RunningStats, SeqTracker
from feed_axis_sim.bag.columns import BlockDecoder, ColumnBlock, RawMessage
from feed_axis_sim.basics.timebase import period_ns, seconds

__all__ = ["SCHEMA", "BLOCK", "REORDER_WINDOW", "PRIORITY", "MAX_LISTED_MOVES", "topic_base"]

SCHEMA = "feed_axis_sim.analysis/1"
#: messages per topic per column block (the statistics are updated block by block)
BLOCK = 4096
#: messages held to restore time order across topics (a recorder writes in arrival order)
REORDER_WINDOW = 8192
#: at equal stamps the setpoint comes first: state k is paired with the setpoint held at k
PRIORITY = {"setpoint": 0, "state": 1, "command": 2, "tcp_deviation": 3, "run_status": 4}
#: moves listed one by one in the result (all of them enter the summary statistics)
MAX_LISTED_MOVES = 1000


def topic_base(topic: str) -> str:
    """The base name of a topic (a bag holds one machine, whatever its namespace)."""
    return topic.rstrip("/").rsplit("/", 1)[-1]



@dataclass
class _Move:
    axis: int
    start_s: float
    start_pos: float
    end_s: float | None = None
    end_pos: float | None = None
    last_outside_s: float | None = None
    last_was_outside: bool = False
    energy_J: float = 0.0
    fe_peak_m: float = 0.0
    settle: float | None = None         # [s] from the start; None: never settled


class _Analyzer:
    """Consumes messages in arrival order; everything else happens in time-ordered blocks."""

    def __init__(self, info: RunInfo, *, settle_band: float | None = None, frf: int | bool = False,
                 plot_points: int = PLOT_POINTS, block: int = BLOCK, window: int = REORDER_WINDOW) -> None:
        self.info = info
        self.block, self.window = block, window
        self.seq: dict[str, SeqTracker] = {}
        self.decoder = BlockDecoder()
        self.heap: list[tuple[int, int, int, int, str, Any]] = []
        self.counter = 0
        self.buf: dict[str, list[Any]] = {b: [] for b in PRIORITY}
        self.counts: dict[str, int] = {b: 0 for b in PRIORITY}
        self.topics: dict[str, str] = {}
        self.types: dict[str, str] = {}
        # a recorder stores what was on the wire: a foreign writer's samples on the suite's
        # topics are told by a stamp that is not seq x period or another CDR size than the
        # stream's (its first own sample's), and are counted, not analysed
        self.tick_ns: dict[str, int] = {}
        for b, hz in (("setpoint", "setpoint_hz"), ("state", "control_hz"), ("command", "control_hz"),
                      ("tcp_deviation", "monitor_hz")):
            rate = info.rate(hz)
            if rate:
                self.tick_ns[b] = period_ns(int(rate))
        self.size: dict[str, int] = {}
        self.foreign: dict[str, int] = {}
        # a move has settled inside the in-position window, not the (wider) contour tunnel
        band = settle_band if settle_band is not None else info.param("monitor.in_position")
        self.band = float(band) if band is not None else 10e-6
        self.frf_request = frf
        self.welch: list[Any] | None = None
        # setpoints not yet consumed by a state block: stamps, positions, moving flags
        self.sp_t = np.zeros(0, dtype=np.int64)
        self.sp_pos = np.zeros((0, 0))
        self.sp_mov = np.zeros((0, 0), dtype=bool)
        self.sp_vel = np.zeros((0, 0))
        self.sp_kind = ""
        self.axis_names: list[str] = []
        self._pulse_last: tuple[float, int] | None = None     # (stamp [s] of the last pulse, count)
        self._pulse_seen = False
        # state-block carries
        control_hz = info.rate("control_hz")
        self.dt: float | None = 1.0 / control_hz if control_hz else None
        self.t_first: int | None = None
        self.t_last: int | None = None
        self.fe = RunningStats()
        self.fe_final: list[float] = []
        self.moved: np.ndarray | None = None
        self.prev_mov: np.ndarray | None = None
        self.prev_sp: np.ndarray | None = None
        self.moves: list[_Move | None] = []
        self.done_moves: list[list[_Move]] = []
        self.n_moves: list[int] = []
        self.settle: list[list[float]] = []       # per axis: settle times of the finished moves
        self.unsettled: list[int] = []
        self.torque, self.current, self.power = RunningStats(), RunningStats(), RunningStats()
        self.energy_pos: np.ndarray | None = None
        self.E_plant_first: np.ndarray | None = None     # energy_motoring of the first state [J]
        self.E_plant_prev: np.ndarray | None = None      # ... of the latest state [J]
        self.energy_neg: np.ndarray | None = None
        self.home: np.ndarray | None = None
        self.cycle_moved = False
        self.cycle_start_E = 0.0
        self.prev_home = True
        self.cycles: list[float] = []
        self.n_cycles = 0
        self.cycles_sum = 0.0
        self.cycles_max = -math.inf
        self.E_total = 0.0
        self.voltage = RunningStats()
        self.saturated = 0
        self.alarm = 0              # commands with the drive braking or halted after an alarm
        self.n_cmd = 0
        self.dev = RunningStats()
        self.dev_over: np.ndarray | None = None
        self.breaches = 0
        self.tol: float | None = None
        self.t_tcp: list[int] = []
        self.status: dict[str, Any] = {}
        self.state_machine = ""
        self.dec_state = Decimator(plot_points)
        self.dec_tcp = Decimator(plot_points)

    # arrival order ----------------------------------------------------------------------------
    def feed(self, topic: str, stamp: int, seq: int, payload: Any, node: str = "") -> None:
        """One message in arrival order: an object with the message field names, or raw CDR."""
        b = topic_base(topic)
        prio = PRIORITY.get(b)
        if prio is None:
            return
        key = topic if b != "run_status" else f"{topic}[{node}]"
        if b in self.tick_ns and self._foreign(key, b, stamp, seq, payload):
            self.foreign[key] = self.foreign.get(key, 0) + 1
            return
        tracker = self.seq.get(key)
        if tracker is None:
            tracker = self.seq[key] = SeqTracker()
            self.topics.setdefault(b, topic)
        tracker.add(seq)
        heapq.heappush(self.heap, (stamp, prio, seq, self.counter, b, payload))
        self.counter += 1
        if len(self.heap) > self.window:
            self._emit(heapq.heappop(self.heap))

    def _foreign(self, key: str, b: str, stamp: int, seq: int, payload: Any) -> bool:
        if stamp != seq * self.tick_ns[b]:
            return True
        if isinstance(payload, RawMessage):
            return self.size.setdefault(key, len(payload.data)) != len(payload.data)
        return False

    # time order -------------------------------------------------------------------------------
    def _emit(self, item: tuple[int, int, int, int, str, Any]) -> None:
        b, msg = item[4], item[5]
        buf = self.buf[b]
        buf.append(msg)
        self.counts[b] += 1
        if len(buf) >= self.block:
            self._flush(b)

    def _flush(self, b: str) -> None:
        msgs = self.buf[b]
        if not msgs:
            return
        self.buf[b] = []
        getattr(self, f"_block_{b}")(self.decoder.block(msgs))

    def finish(self) -> None:
        while self.heap:
            self._emit(heapq.heappop(self.heap))
        for b in PRIORITY:
            self._flush(b)
        for i, mv in enumerate(self.moves):
            if mv is not None:
                self._close_move(i, mv)

    # setpoints --------------------------------------------------------------------------------
    def _block_setpoint(self, blk: ColumnBlock) -> None:
        t = blk.stamps()
        n = len(blk)
        if blk.has("ideal_position"):
            # pulse train: the table is commanded to move while pulses come; it is at standstill
            # once no pulse came for two pulse periods
            self.sp_kind = "pulse"
            pos = blk.col("ideal_position").reshape(-1, 1)
            count = blk.col("pulse_count").astype(np.int64)
            freq = blk.col("pulse_frequency_hz")
            ts = seconds(t)
            mov = np.zeros(n, dtype=bool)
            last = self._pulse_last
            for k in range(n):   # pulses are rare events: a Python loop is cheap here
                if last is None or count[k] != last[1]:
                    if last is not None:
                        self._pulse_seen = True
                    last = (ts[k], int(count[k]))
                hold = 2.0 / freq[k] if freq[k] > 0 else 0.0
                mov[k] = self._pulse_seen and ts[k] - last[0] < hold
            self._pulse_last = last
            vel = np.full((n, 1), np.nan)
            self.axis_names = ["x"]
        else:
            self.sp_kind = "axes"
            pos = blk.col("position").reshape(n, -1)
            vel = blk.col("velocity").reshape(n, -1)
            mov = vel != 0.0
            if not self.axis_names:
                names = list(getattr(blk.first, "axis_names", ()))
                self.axis_names = names or [f"axis{i}" for i in range(pos.shape[1])]
        if self.sp_pos.shape[0] == 0 or self.sp_pos.shape[1] != pos.shape[1]:
            self.sp_t, self.sp_pos, self.sp_mov, self.sp_vel = t, pos, mov.reshape(pos.shape), vel
        else:
            self.sp_t = np.concatenate([self.sp_t, t])
            self.sp_pos = np.concatenate([self.sp_pos, pos])
            self.sp_mov = np.concatenate([self.sp_mov, mov.reshape(pos.shape)])
            self.sp_vel = np.concatenate([self.sp_vel, vel])
        if self.sp_t.size > 16 * self.block:
            # no state consumed them (a bag without states, or states far behind): bounded
            keep = self.sp_t.size - 8 * self.block
            self.sp_t, self.sp_pos = self.sp_t[keep:], self.sp_pos[keep:]
            self.sp_mov, self.sp_vel = self.sp_mov[keep:], self.sp_vel[keep:]

    # states -----------------------------------------------------------------------------------
    def _block_state(self, blk: ColumnBlock) -> None:
        self._flush("setpoint")        # every setpoint up to this block's last stamp is in
        t = blk.stamps()
        n = t.size
        if self.t_first is None:
            self.t_first = int(t[0])
            self.state_machine = str(getattr(blk.first, "machine", ""))
        if self.dt is None:
            self.dt = seconds(float(np.median(np.diff(t)))) if n > 1 else 1e-3
        self.t_last = int(t[-1])
        dt = self.dt
        fb, load, vel, cur, trq, pw = (blk.col(f).reshape(n, -1) for f in (
            "axis_position", "load_position", "axis_velocity", "motor_current", "motor_torque",
            "electrical_power"))
        self.torque.feed(trq)
        self.current.feed(cur)
        self.power.feed(pw)
        pos_e = np.clip(pw, 0.0, None)
        e_pos = pos_e.sum(axis=0) * dt          # motoring only, per motor [J]
        e_neg = np.clip(pw, None, 0.0).sum(axis=0) * dt
        self.energy_pos = e_pos if self.energy_pos is None else self.energy_pos + e_pos
        self.energy_neg = e_neg if self.energy_neg is None else self.energy_neg + e_neg
        e_tick = pos_e.sum(axis=1) * dt         # motoring energy of each tick, all motors [J]
        if blk.has("energy_motoring") and np.size(getattr(blk.first, "energy_motoring", ())):
            # the plant integrates max(V i, 0) at its own step (finer than the control period):
            # prefer its running total; the increments share the energy out over the ticks
            cum = blk.col("energy_motoring").reshape(n, -1)
            if self.E_plant_first is None:
                self.E_plant_first = self.E_plant_prev = cum[0].copy()
            if self.E_plant_prev is not None and cum.shape[1] == self.E_plant_prev.shape[0]:
                e_tick = np.diff(np.vstack([self.E_plant_prev, cum]), axis=0).sum(axis=1)
                self.E_plant_prev = cum[-1].copy()
        series: dict[str, np.ndarray] = {"state.t_s": seconds(t - self.t_first)}
        for name, arr in (("axis_position", fb), ("load_position", load), ("axis_velocity", vel),
                          ("motor_current", cur), ("motor_torque", trq), ("electrical_power", pw)):
            for j in range(arr.shape[1]):
                series[f"state.{name}[{j}]"] = arr[:, j]
        if self.sp_t.size:
            idx = np.clip(np.searchsorted(self.sp_t, t, side="right") - 1, 0, self.sp_t.size - 1)
            sp = self.sp_pos[idx]
            mov = self.sp_mov[idx]
            na = min(sp.shape[1], fb.shape[1])
            e = sp[:, :na] - fb[:, :na]
            self._following(t, e, mov[:, :na], sp[:, :na], e_tick)
            for j in range(na):
                series[f"setpoint.position[{j}]"] = sp[:, j]
                series[f"following_error[{j}]"] = e[:, j]
                if self.sp_kind == "axes":
                    series[f"setpoint.velocity[{j}]"] = self.sp_vel[idx, j]
            if self.frf_request:
                self._frf_feed(sp[:, :na], load[:, :na])
            # drop the setpoints no later state can hold (keep the one held at the last tick)
            keep = max(0, int(idx[-1]))
            self.sp_t, self.sp_pos = self.sp_t[keep:], self.sp_pos[keep:]
            self.sp_mov, self.sp_vel = self.sp_mov[keep:], self.sp_vel[keep:]
        self.E_total += float(e_tick.sum())
        self.dec_state.feed(series)

    def _following(self, t: np.ndarray, e: np.ndarray, mov: np.ndarray, sp: np.ndarray,
                   e_tick: np.ndarray) -> None:
        n, na = e.shape
        ts = t * 1e-9
        self.fe.feed(e)
        self.fe_final = e[-1].tolist()
        if self.moved is None or self.prev_mov is None or self.prev_sp is None or self.home is None:
            self.moved = np.zeros(na, dtype=bool)
            self.prev_mov = np.zeros(na, dtype=bool)
            self.prev_sp = sp[0].copy()
            self.home = sp[0].copy()
            self.moves = [None] * na
            self.done_moves = [[] for _ in range(na)]
            self.n_moves = [0] * na
            self.settle = [[] for _ in range(na)]
            self.unsettled = [0] * na
        # standstill after a move: setpoint velocity zero and some move before
        moved_before = np.logical_or.accumulate(np.vstack([self.moved, mov]), axis=0)[:-1]
        still = ~mov & moved_before
        self._still_feed(e, still)
        outside = np.abs(e) > self.band
        E_cum = np.cumsum(e_tick)
        E_before = self.E_total
        for i in range(na):
            m = mov[:, i]
            prev = np.concatenate([[self.prev_mov[i]], m[:-1]])
            starts = np.flatnonzero(m & ~prev)
            ends = np.flatnonzero(~m & prev)
            bounds = [0, *starts.tolist(), n]
            for s_i in range(len(bounds) - 1):
                a, b = bounds[s_i], bounds[s_i + 1]
                if s_i > 0:                      # a move starts at a
                    open_move = self.moves[i]
                    if open_move is not None:
                        self._close_move(i, open_move)
                    start_pos = float(sp[a - 1, i]) if a > 0 else float(self.prev_sp[i])
                    self.moves[i] = _Move(i, float(ts[a]), start_pos)
                    self.n_moves[i] += 1
                mv = self.moves[i]
                if mv is None or a >= b:
                    continue
                seg_out = np.flatnonzero(outside[a:b, i])
                if seg_out.size:
                    mv.last_outside_s = float(ts[a + seg_out[-1]])
                mv.last_was_outside = bool(outside[b - 1, i])
                mv.energy_J += float(E_cum[b - 1] - (E_cum[a - 1] if a > 0 else 0.0))
                mv.fe_peak_m = max(mv.fe_peak_m, float(np.abs(e[a:b, i]).max()))
                seg_end = ends[(ends >= a) & (ends < b)]
                if seg_end.size and mv.end_s is None:
                    mv.end_s = float(ts[seg_end[0]])
                    mv.end_pos = float(sp[seg_end[0], i])
        # closed cycles: every axis back at standstill at the start position after a move
        home = np.asarray(~mov.any(axis=1) & np.all(np.abs(sp - self.home) <= 1e-12, axis=1))
        any_mov = np.asarray(mov.any(axis=1))
        prev_home = np.concatenate([[self.prev_home], home[:-1]])
        arrivals = np.flatnonzero(home & ~prev_home)
        last_cut = -1
        for c in arrivals.tolist():
            seg_moved = self.cycle_moved or bool(any_mov[last_cut + 1:c + 1].any())
            if seg_moved:
                E_at = E_before + float(E_cum[c])
                e_cyc = E_at - self.cycle_start_E
                self.n_cycles += 1
                self.cycles_sum += e_cyc
                self.cycles_max = max(self.cycles_max, e_cyc)
                if len(self.cycles) < MAX_LISTED_MOVES:      # bounded: the first ones listed
                    self.cycles.append(e_cyc)
                self.cycle_start_E = E_at
                self.cycle_moved = False
                last_cut = c
        self.cycle_moved = self.cycle_moved or bool(any_mov[last_cut + 1:].any())
        self.prev_home = bool(home[-1])
        self.moved = moved_before[-1] | mov[-1]
        self.prev_mov = mov[-1].copy()
        self.prev_sp = sp[-1].copy()

    def _still_feed(self, e: np.ndarray, still: np.ndarray) -> None:
        na = e.shape[1]
        if not hasattr(self, "_still"):
            self._still = {"n": np.zeros(na, dtype=np.int64), "sq": np.zeros(na), "peak": np.zeros(na)}
        s = self._still
        for i in range(na):
            x = e[still[:, i], i]
            if x.size:
                s["n"][i] += x.size
                s["sq"][i] += float((x * x).sum())
                s["peak"][i] = max(s["peak"][i], float(np.abs(x).max()))

    def _close_move(self, i: int, mv: _Move) -> None:
        self.moves[i] = None
        dt = self.dt or 0.0
        if mv.end_s is None or mv.last_was_outside:
            settle = None
            self.unsettled[i] += 1
        else:
            settle = 0.0 if mv.last_outside_s is None else mv.last_outside_s + dt - mv.start_s
            self.settle[i].append(settle)
        mv.settle = settle
        if len(self.done_moves[i]) < MAX_LISTED_MOVES:
            self.done_moves[i].append(mv)

    def _frf_feed(self, u: np.ndarray, y: np.ndarray) -> None:
        from feed_axis_sim.analysis.frf import WelchH1
        if self.welch is None:
            assert self.dt is not None          # set by the first state block
            fs = 1.0 / self.dt
            nper = (int(self.frf_request) if not isinstance(self.frf_request, bool)
                    else 2 ** max(4, int(math.floor(math.log2(max(fs / 2.0, 16.0))))))
            self.welch = [WelchH1(fs, nper, detrend="linear") for _ in range(u.shape[1])]
        for i, w in enumerate(self.welch):
            w.feed(u[:, i], y[:, i])

    # commands, deviations, status -------------------------------------------------------------
    def _block_command(self, blk: ColumnBlock) -> None:
        self.voltage.feed(blk.col("voltage").reshape(len(blk), -1))
        self.saturated += int(np.count_nonzero(blk.col("saturated")))
        if blk.has("drive_state"):
            self.alarm += int(np.count_nonzero(blk.col("drive_state")))
        self.n_cmd += len(blk)

    def _block_tcp_deviation(self, blk: ColumnBlock) -> None:
        t = blk.stamps()
        dev = blk.col("deviation").reshape(len(blk), -1)
        tol = blk.col("tolerance").reshape(len(blk))
        self.dev.feed(dev)
        over = (np.abs(dev) > tol[:, None]).sum(axis=0)
        self.dev_over = over if self.dev_over is None else self.dev_over + over
        self.breaches += int(np.count_nonzero(blk.col("breach")))
        self.tol = float(tol[-1])
        if not self.t_tcp:
            self.t_tcp = [int(t[0])]
        self.t_tcp[1:] = [int(t[-1])]
        t0 = self.t_first if self.t_first is not None else self.t_tcp[0]
        series = {"tcp.t_s": seconds(t - t0)}
        for j in range(dev.shape[1]):
            series[f"tcp.deviation[{j}]"] = dev[:, j]
        series["tcp.tolerance"] = tol
        self.dec_tcp.feed(series)

    def _block_run_status(self, blk: ColumnBlock) -> None:
        for m in blk.objects():
            rec = {"state": int(m.state), "sim_time_s": float(m.sim_time_s),
                   "wall_time_s": float(m.wall_time_s), "cycles": int(m.cycles),
                   "mode": str(m.mode), "message": str(m.message)}
            self.status.setdefault(str(m.node), {})["last"] = rec
            if int(m.state) in (2, 3):
                self.status[str(m.node)]["end"] = rec

    # result -------------------------------------------------------------------------------------
    def result(self) -> dict[str, Any]:
        info = self.info
        machine = info.machine or self.state_machine
        dt = self.dt
        rates = {k: info.rates.get(k) for k in ("control_hz", "setpoint_hz", "monitor_hz")}
        if rates["control_hz"] is None and dt:
            rates["control_hz"] = round(1.0 / dt, 6)
        t_first = self.t_first if self.t_first is not None else 0
        sim_time = (None if self.t_first is None or self.t_last is None
                    else seconds(self.t_last - self.t_first) + (dt or 0.0))
        out: dict[str, Any] = {
            "schema": SCHEMA,
            "machine": machine,
            "clock_mode": info.clock_mode,
            "axes": list(self.axis_names),
            "rates_hz": rates,
            "sim_time_s": sim_time,
            "samples": {b: self.counts[b] for b in ("setpoint", "state", "command", "tcp_deviation",
                                                       "run_status")},
        }
        na = len(self.fe_final)
        still = getattr(self, "_still", None)
        out["following_error"] = {
            "peak_m": self.fe.peak_list(),
            "rms_m": self.fe.rms_list(),
            "final_m": list(self.fe_final),
            "standstill_peak_m": still["peak"].tolist() if still is not None else [None] * na,
            "standstill_rms_m": (np.sqrt(still["sq"] / np.maximum(still["n"], 1)).tolist()
                                 if still is not None else [None] * na),
            "standstill_samples": still["n"].tolist() if still is not None else [0] * na,
        }
        move_list = []
        for i in range(na):
            for mv in self.done_moves[i]:
                move_list.append({
                    "axis": i, "start_s": mv.start_s - seconds(t_first),
                    "end_s": None if mv.end_s is None else mv.end_s - seconds(t_first),
                    "distance_m": None if mv.end_pos is None else mv.end_pos - mv.start_pos,
                    "settle_time_s": mv.settle,
                    "settle_after_end_s": (None if mv.settle is None or mv.end_s is None
                                           else mv.start_s + mv.settle - mv.end_s),
                    "energy_motoring_J": mv.energy_J, "following_error_peak_m": mv.fe_peak_m})
        out["moves"] = {
            "band_m": self.band,
            "count": list(self.n_moves),
            "unsettled": list(self.unsettled),
            "settle_time_max_s": [max(s) if s else None for s in self.settle],
            "settle_time_mean_s": [float(np.mean(s)) if s else None for s in self.settle],
            "list": move_list,
            "listed_max": MAX_LISTED_MOVES,
        }
        if self.dev.n:
            monitor_hz = info.rate("monitor_hz")
            period = (1.0 / monitor_hz if monitor_hz
                      else (seconds(self.t_tcp[-1] - self.t_tcp[0]) / max(self.dev.n - 1, 1)))
            over = self.dev_over if self.dev_over is not None else np.zeros(0)
            out["tcp_deviation"] = {
                "peak_m": self.dev.peak_list(), "p2p_m": self.dev.p2p_list(), "rms_m": self.dev.rms_list(),
                "tolerance_m": self.tol,
                "time_over_tolerance_s": (over * period).tolist(),
                "breaches": self.breaches, "breach_time_s": self.breaches * period,
            }
        else:
            out["tcp_deviation"] = None
        sampled = self.energy_pos.tolist() if self.energy_pos is not None else []
        if self.E_plant_first is not None:
            motoring, source = (self.E_plant_prev - self.E_plant_first).tolist(), "plant"
        else:
            motoring, source = sampled, "sampled"
        out["energy"] = {
            "source": source,
            "motoring_J": float(np.sum(motoring)) if motoring else 0.0,
            "motoring_per_motor_J": motoring,
            "motoring_sampled_J": float(np.sum(sampled)) if sampled else 0.0,
            "regenerated_sampled_J": abs(float(self.energy_neg.sum())) if self.energy_neg is not None else 0.0,
            "cycles": self.n_cycles,
            "per_cycle_J": list(self.cycles),
            "per_cycle_mean_J": self.cycles_sum / self.n_cycles if self.n_cycles else None,
            "per_cycle_max_J": self.cycles_max if self.n_cycles else None,
        }
        out["drive"] = {
            "torque_peak_Nm": self.torque.peak_list(), "torque_rms_Nm": self.torque.rms_list(),
            "current_peak_A": self.current.peak_list(), "current_rms_A": self.current.rms_list(),
            "power_peak_W": self.power.peak_list(),
            "voltage_peak_V": self.voltage.peak_list(), "voltage_rms_V": self.voltage.rms_list(),
            "saturated_fraction": self.saturated / self.n_cmd if self.n_cmd else None,
            "saturated_ticks": self.saturated, "alarm_ticks": self.alarm,
        }
        out["messages"] = {k: {**v.result(self._expected(k)), "foreign": self.foreign.get(k, 0)}
                           for k, v in sorted(self.seq.items())}
        for k in sorted(set(self.foreign) - set(self.seq)):         # nothing of our own on it
            out["messages"][k] = {**SeqTracker().result(self._expected(k)), "foreign": self.foreign[k]}
        out["loop"] = self._loop(out["messages"])
        return out

    def _expected(self, key: str) -> int | None:
        """Messages a complete run holds: duration x rate (None when unknown)."""
        b = topic_base(key.split("[")[0])
        dur = self._duration()
        hz = {"setpoint": "setpoint_hz", "state": "control_hz", "command": "control_hz",
              "tcp_deviation": "monitor_hz"}.get(b)
        rate = self.info.rate(hz) if hz is not None else None
        control_hz = self.info.rate("control_hz")
        if not dur or not rate or not control_hz:
            return None
        n = int(round(float(dur) * control_hz))
        d = int(round(control_hz / rate))
        return -(-n // d)

    def _duration(self) -> float | None:
        """The run's length [s]: the parameter, or (0 = one reference cycle / pulse train) the
        length the machine derives from its parameters, as the nodes do."""
        if hasattr(self, "_dur"):
            return self._dur
        dur = self.info.param("duration")
        self._dur: float | None = float(dur) if dur else None
        if self._dur is not None and self._dur < 0:     # a run with no end (realtime, stopped): none expected
            self._dur = None
            return None
        if self._dur is None and self.info.parameters:
            try:
                from feed_axis_sim.params import parse_run_config
                from feed_axis_sim.sim.machines import build_machine
                self._dur = float(build_machine(parse_run_config(self.info.parameters)).duration)
            except Exception:  # noqa: BLE001 - an older or foreign parameter set: unknown
                self._dur = None
        return self._dur

    def _loop(self, messages: dict[str, Any]) -> dict[str, Any] | None:
        """Loop timing of a realtime run: what the bag holds (run_status, skipped samples)."""
        if self.info.clock_mode != "realtime" and not any(
                s.get("last", {}).get("mode") == "realtime" for s in self.status.values()):
            return None
        out: dict[str, Any] = {}
        plant = self.status.get("plant_integrator", {}).get("end") or \
            self.status.get("plant_integrator", {}).get("last")
        if plant:
            out.update({"sim_time_s": plant["sim_time_s"], "wall_time_s": plant["wall_time_s"],
                        "cycles": plant["cycles"],
                        "real_time_factor": (plant["sim_time_s"] / plant["wall_time_s"]
                                             if plant["wall_time_s"] > 0 else None)})
            try:        # the plant may put its loop statistics into the DONE message as JSON
                extra = json.loads(plant["message"]) if plant["message"].startswith("{") else None
            except json.JSONDecodeError:
                extra = None
            if isinstance(extra, dict):
                out["loop"] = extra.get("loop", extra)
        for k, v in messages.items():
            b = topic_base(k.split("[")[0])
            if b in ("state", "setpoint"):
                # a realtime plant that catches up publishes one state for several periods;
                # a late setpoint timer skips samples: both show as missing sequence numbers
                out[f"{b}_skipped"] = v["missing"]
        return out


