"""What a stage accepts from the wire: the shape of each incoming sample and its sequence.

A node converts a received message to its record and asks :class:`InputCheck` whether the
record is one its stage can use; a refused one is dropped at the edge, counted and reported
(on /diagnostics), and never reaches the stage. The checks are structural, plus finiteness
where no later policy exists:

==============  ==================================================================================
every sample    its stamp is its seq times the stream's period (the schedule's ``stamp_ns``)
setpoint        the machine's axis names (or ``ros.joint_names``), one position, velocity and
                acceleration per axis; values are *not* checked here: a non-finite or outside
                setpoint goes to the stage's own policy (the setpoint guard: reject and hold),
                which the batch path shares; a pulse train: direction +1/-1, microsteps >= 1
state           the machine's name, every array of the plant's own length, every value finite
                (a plant never publishes a non-finite state: it stops with a divergence first)
command         the plant's input channels by name, one voltage each, finite and within what the
                drive's amplifier gives (the controller's V_max, the stepper driver's supply); a
                known drive state
==============  ==================================================================================

:class:`SequenceCheck` rejects duplicated and out-of-order samples by ``seq``, and, given the
newest ``seq`` the run's clock allows (realtime: the time since the plant's tick 0), samples
from the future: one such sample, stamped as its seq says, would otherwise hold back the
producer's own samples as out of order. In realtime a stream that has been silent (nothing
accepted) for ``resync_s`` restarts from whatever arrives next, so a wild ``seq`` within the
clock's reach costs at most that long, not the run.
"""
from __future__ import annotations

import math
from typing import Any, Protocol

import numpy as np
import numpy.typing as npt

from feed_axis_sim.basics.records import CommandSample, PulseTrainSample, SetpointSample, StateSample
from feed_axis_sim.sim.stages import speed_channels
from feed_axis_sim.basics.timebase import period_ns

__all__ = ["InputCheck", "SequenceCheck"]


class _Sequenced(Protocol):
    @property
    def stamp_ns(self) -> int: ...

    @property
    def seq(self) -> int: ...


def _finite(values: npt.ArrayLike) -> bool:
    return bool(np.all(np.isfinite(np.asarray(values, dtype=float))))


class InputCheck:
    """Structural checks of incoming samples against one machine (see module docstring)."""

    # any machine of sim.machines: beyond the Machine protocol it reads plant_model,
    # voltage_limits() and axis_names (optional), which each machine class has
    def __init__(self, machine: Any) -> None:
        self.machine_name = machine.name
        axes = tuple(getattr(machine, "axis_names", ()) or ())
        joints = tuple(machine.cfg.ros.joint_names)
        if machine.setpoint_type[1] is PulseTrainSample:
            self.axis_names: tuple[tuple[str, ...], ...] = ()
        else:
            n = len(axes) if axes else len(joints)
            # the generator names the machine's axes; a replayed JointTrajectory its joints
            self.axis_names = tuple(dict.fromkeys(a for a in (axes, joints) if len(a) == n))
        plant = machine.plant_model
        #: where the drive closes the velocity loop the commands are speed setpoints
        self.speed_commands = machine.cfg.rates.velocity_periods > 0
        self.channels = speed_channels(plant.input_names) if self.speed_commands else tuple(plant.input_names)
        self.voltage_limits = tuple(machine.voltage_limits())
        stage = machine.plant_stage()
        rates = machine.cfg.rates
        ref = stage.observe(stage.initial_state(), np.zeros(stage.n_inputs), 0, rates.control_hz)
        # every stream stamps sample k with k periods (stamp_ns): a stamp that does not match
        # its seq is not from this machine's schedule (and a wild seq cannot pose as one)
        self.tick_ns = {"setpoint": period_ns(rates.setpoint_hz), "control": period_ns(rates.control_hz)}
        self.state_lengths = {k: int(np.size(v)) for k, v in ref.fields().items() if isinstance(v, np.ndarray)}

    def setpoint(self, sp: SetpointSample | PulseTrainSample) -> str:
        """"" when the stage can use ``sp``, else the reason (``kind: detail``)."""
        if sp.stamp_ns != sp.seq * self.tick_ns["setpoint"]:
            return _stamp_reason(sp, self.tick_ns["setpoint"])
        if isinstance(sp, PulseTrainSample):
            if sp.direction not in (1, -1):
                return f"malformed: direction {sp.direction} (must be +1 or -1)"
            if sp.microsteps < 1:
                return f"malformed: microsteps {sp.microsteps} (must be >= 1)"
            return ""
        if tuple(sp.axis_names) not in self.axis_names:
            return f"unknown axis names: {list(sp.axis_names)[:4]} (expected {list(self.axis_names[0])})"
        n = len(sp.axis_names)
        for f in ("position", "velocity", "acceleration"):
            if len(getattr(sp, f)) != n:
                return f"wrong length: {f} has {len(getattr(sp, f))} values for {n} axes"
        return ""

    def state(self, st: StateSample) -> str:
        """"" when the stage can use ``st``, else the reason (``kind: detail``)."""
        if st.stamp_ns != st.seq * self.tick_ns["control"]:
            return _stamp_reason(st, self.tick_ns["control"])
        if st.machine != self.machine_name:
            return f"wrong machine: {st.machine[:40]!r} (this is {self.machine_name})"
        values: list[npt.ArrayLike] = []
        for f, n in self.state_lengths.items():
            v = getattr(st, f)
            size = v.size if isinstance(v, np.ndarray) else np.size(v)
            if size != n:
                return f"wrong length: {f} has {size} values, the plant has {n}"
            values.append(v)
        # one pass over all of them (this runs for every state, on the lockstep critical path)
        if not np.isfinite(np.concatenate(values, dtype=float)).all():
            bad = next(f for f, v in zip(self.state_lengths, values) if not _finite(v))
            return f"not finite: {bad}"
        return ""

    def command(self, cmd: CommandSample) -> str:
        """"" when the plant can apply ``cmd``, else the reason (``kind: detail``)."""
        if cmd.stamp_ns != cmd.seq * self.tick_ns["control"]:
            return _stamp_reason(cmd, self.tick_ns["control"])
        if tuple(cmd.channel_names) != self.channels:
            return f"unknown channels: {list(cmd.channel_names)[:4]} (expected {list(self.channels)})"
        if self.speed_commands:
            if len(cmd.velocity) != len(self.channels) or cmd.voltage:
                return (f"wrong length: {len(cmd.velocity)} speeds and {len(cmd.voltage)} voltages for "
                        f"{len(self.channels)} speed channels")
            if not _finite(cmd.velocity):
                return "not finite: velocity"
            return "" if cmd.drive_state in (0, 1, 2) else f"malformed: drive state {cmd.drive_state}"
        if len(cmd.voltage) != len(self.channels):
            return f"wrong length: {len(cmd.voltage)} voltages for {len(self.channels)} channels"
        if not _finite(cmd.voltage):
            return "not finite: voltage"
        for name, v, lim in zip(self.channels, cmd.voltage, self.voltage_limits):
            if abs(v) > lim * (1.0 + 1e-9):     # no amplifier here gives more; the controller clamps
                return f"beyond the drive's voltage: {name} {v:.4g} V (limit {lim:g} V)"
        if cmd.drive_state not in (0, 1, 2):
            return f"malformed: drive state {cmd.drive_state}"
        return ""


def _stamp_reason(rec: _Sequenced, tick_ns: int) -> str:
    return f"stamp not of its seq: {rec.stamp_ns} ns for seq {rec.seq} (expected {rec.seq * tick_ns} ns)"


class SequenceCheck:
    """Duplicated or out-of-order samples of one stream, by ``seq``.

    ``next_only``: lockstep streams where every tick comes, in order (state k, command k):
    only the next ``seq`` is accepted. Otherwise ``seq`` must increase (gaps are lost or
    skipped samples, allowed), or with ``repeat`` not decrease (realtime commands: the
    controller's timer and the plant's are not in step, so a state may be answered twice,
    the later command the newer); after ``resync_s`` without an accepted sample (``now`` in
    seconds, any monotonic clock) the next sample is accepted whatever its ``seq``.
    """

    def __init__(self, next_only: bool = False, resync_s: float | None = None, repeat: bool = False) -> None:
        self.next_only, self.resync_s, self.repeat = next_only, resync_s, repeat
        self.last: int | None = None
        self.t_last = -math.inf

    def accept(self, seq: int, now: float = 0.0, newest: int | None = None) -> str:
        """"" and ``seq`` is the stream's latest, or the reason it is refused; ``newest``: the
        largest ``seq`` a sample can have at ``now`` (None: not known)."""
        if newest is not None and seq > newest:
            return f"from the future: seq {seq}, the run's clock is at most at {newest}"
        if self.next_only:
            expected = 0 if self.last is None else self.last + 1
            if seq != expected:
                return f"out of sequence: seq {seq}, expected {expected}"
        elif self.last is not None and (seq < self.last or (seq == self.last and not self.repeat)):
            if self.resync_s is None or now - self.t_last <= self.resync_s:
                return f"duplicated or out of order: seq {seq} after {self.last}"
        self.last, self.t_last = seq, now
        return ""
