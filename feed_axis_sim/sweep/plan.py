"""A sweep's definition: the base configuration, what each variant runs, the variants, the chunks.

:meth:`SweepPlan.make` validates everything before anything runs: each varied name against
the machine's schema (an unknown one is refused with the nearest known name), each value by
the schema's rule for that parameter (type, bounds, choices), and each variant's whole
configuration, cross-field rules included, by building its machine as a run does
(:func:`check_variants`; on the cluster for large sweeps, still before any run starts).

What a variant runs (:attr:`SweepPlan.kind`):

* ``run``: a batch run (``simulate``) and its metrics (``run_metrics``);
* ``study``: the study ``NAME`` and the scalars of its result;
* ``kv``: ``--study servo-kv-sweep`` with ``controller.kv_per_min`` varied: the variants that
  differ in kv alone run as one task on the study's R-row vectorised stepper, one row per kv,
  and the cost C of eq. (22) is taken over each such group, as the study takes it over its table.
"""
from __future__ import annotations

import difflib
import itertools
import json
import math
import secrets
from dataclasses import dataclass
from typing import Any, Sequence

from feed_axis_sim.params import ParameterError, RunConfig, flatten
from feed_axis_sim.sweep.space import GridAxis, RandomAxis, Space, parse_grid, parse_random
from feed_axis_sim.sweep.tasks import KV_PARAMETER, Job, run_metric_names

__all__ = ["SweepPlan", "MAX_CHUNK", "KV_ROWS", "chunk_sizes", "study_machine", "refusal"]

#: at most this many variants per task (a killed worker loses at most one chunk of work; a
#: chunk of servo batch runs that share a plant steps as that many rows of one loop)
MAX_CHUNK = 64
#: at most this many kv rows per vectorised task
KV_ROWS = 64


def study_machine(study: str) -> str | None:
    """The machine a study is for, from its name (None: any)."""
    if study.startswith("servo-"):
        return "servo_axis"
    if study.startswith("stepper-"):
        return "stepper_stage"
    if study.startswith("gantry-") or study == "identify-gantry":
        return "gantry"
    return None


def chunk_sizes(n_variants: int, workers: int) -> list[int]:
    """Variants per task, in the order the tasks go out (guided self-scheduling): each takes
    1/(2 x workers) of what is left, at most :data:`MAX_CHUNK`; the tasks shrink towards the
    end, so the workers finish within a small task of each other instead of one idling for
    a whole chunk's time (tasks run back to back on each worker: bench/sweep_throughput.py)."""
    sizes, left = [], n_variants
    while left > 0:
        sizes.append(max(1, min(MAX_CHUNK, math.ceil(left / (2 * max(workers, 1))))))
        left -= sizes[-1]
    return sizes


@dataclass(frozen=True)
class SweepPlan:
    """A validated sweep (see the module docstring).

    Attributes
    ----------
    cfg : RunConfig
        The base configuration (files, ``--set`` and ``--duration`` applied).
    kind : str
        ``run``, ``study`` or ``kv``.
    study : str or None
    space : Space
        The variants, values converted by the schema.
    metrics : tuple of str or None
        The metric columns kept (None: all).
    chunk : int or None
        Variants per task (None: :func:`chunk_sizes`).
    """

    cfg: RunConfig
    kind: str
    study: str | None
    space: Space
    metrics: tuple[str, ...] | None
    chunk: int | None = None

    @classmethod
    def make(cls, cfg: RunConfig, study: str | None, grid: Sequence[str], random: Sequence[str],
             samples: int | None, seed: int | None, metrics: Sequence[str] | None = None,
             chunk: int | None = None) -> "SweepPlan":
        """Parse and validate a sweep (every value by the schema; :func:`check_variants` does
        the cross-field rules)."""
        from feed_axis_sim.sim.machines import machine_schema
        if study is not None:
            from feed_axis_sim.analysis.studies import study_names
            names = study_names()
            if study not in names:
                near = difflib.get_close_matches(study, names, n=1)
                raise ParameterError("--study", f"unknown study '{study}'"
                                     + (f" (did you mean '{near[0]}'?)" if near else "")
                                     + f"; studies: {', '.join(names)}")
            need = study_machine(study)
            if need and need != cfg.machine:
                raise ParameterError("--study", f"study '{study}' is for a {need} file, this one is {cfg.machine}")
        if chunk is not None and chunk < 1:
            raise ParameterError("--chunk", f"must be >= 1, got {chunk}")
        g_axes: list[GridAxis] = [parse_grid(g) for g in grid]
        r_axes: list[RandomAxis] = [parse_random(r) for r in random]
        schema = machine_schema(cfg.machine)
        axes: list[GridAxis | RandomAxis] = [*g_axes, *r_axes]
        for a in axes:
            if a.name not in schema:
                near = difflib.get_close_matches(a.name, list(schema), n=1, cutoff=0.6)
                raise ParameterError(a.name, "unknown parameter" + (f" (did you mean '{near[0]}'?)" if near else ""))
            if a.name in ("machine", "clock_mode", "setpoints_from"):
                raise ParameterError(a.name, "a sweep varies the machine's parameters, not the run's kind")
        base = flatten(cfg.sections)
        nominal = {a.name: base.get(a.name) for a in r_axes}
        if r_axes and seed is None:
            seed = secrets.randbelow(2**31)
        space = Space.build(g_axes, r_axes, samples, seed, nominal)
        space = space.converted(lambda name, v: _plain(schema[name].check(name, v)))
        kind = "run" if study is None else ("kv" if study == "servo-kv-sweep" and KV_PARAMETER in space.names
                                             else "study")
        sel = tuple(m.strip() for m in metrics if m.strip()) if metrics else None
        if sel and kind == "run":        # a study's columns are known once it ran (command.py warns)
            known = run_metric_names()
            for m in sel:
                if m.split(".")[0] not in known:
                    raise ParameterError("--metrics", f"unknown metric '{m}'; metrics of this sweep: {', '.join(known)}")
        return cls(cfg, kind, study, space, sel, chunk)

    # --- variants and tasks ----------------------------------------------------------------

    def __len__(self) -> int:
        return len(self.space)

    def variants(self) -> list[tuple[int, dict[str, Any]]]:
        """(index, {name: value}) of every variant, in index order."""
        return list(self.space.variants())

    def group_key(self, values: dict[str, Any]) -> str:
        """Variants with one key differ in kv alone (``kv``: one vectorised group)."""
        return json.dumps({k: v for k, v in values.items() if k != KV_PARAMETER}, sort_keys=True)

    def jobs(self, variants: Sequence[tuple[int, dict[str, Any]]], workers: int,
             validate_only: bool = False) -> list[Job]:
        """``variants`` in tasks: contiguous chunks, or for ``kv`` the groups of equal non-kv
        values, each in pieces of at most :data:`KV_ROWS` rows."""
        if self.kind == "kv" and not validate_only:
            groups: dict[str, list[tuple[int, dict[str, Any]]]] = {}
            for v in variants:
                groups.setdefault(self.group_key(v[1]), []).append(v)
            pieces = [g[j:j + KV_ROWS] for g in groups.values() for j in range(0, len(g), KV_ROWS)]
        else:
            n = len(variants)
            sizes = [self.chunk] * math.ceil(n / self.chunk) if self.chunk else chunk_sizes(n, workers)
            ends = list(itertools.accumulate(sizes))
            pieces = [list(variants[e - k:e]) for k, e in zip(sizes, ends)]
        return [Job(self.kind, self.study, self.cfg.sections, self.cfg.source, tuple(p), self.metrics, validate_only)
                for p in pieces]

    def check(self, variants: Sequence[tuple[int, dict[str, Any]]]) -> None:
        """Build every variant's configuration and machine here; the first refused one raises
        :class:`ParameterError` naming the variant, its values and the rule."""
        from feed_axis_sim.sweep.tasks import build_checked, variant_config
        base = flatten(self.cfg.sections)
        for i, values in variants:
            try:
                build_checked(variant_config(base, values, self.cfg.source))
            except ParameterError as err:
                raise refusal(i, values, str(err)) from None

    # --- description -------------------------------------------------------------------------

    def describe(self) -> dict[str, Any]:
        """JSON-able: with the base parameter file, what :meth:`from_description` rebuilds."""
        return {"machine": self.cfg.machine, "kind": self.kind, "study": self.study,
                "run": self.study is None, **self.space.describe(),
                "metrics": list(self.metrics) if self.metrics else None, "chunk": self.chunk,
                "variants": len(self)}

    @classmethod
    def from_description(cls, desc: dict[str, Any], cfg: RunConfig) -> "SweepPlan":
        """The plan ``desc`` (:meth:`describe`) was made from, over the base ``cfg``."""
        grid = [f"{g['name']}={g['spec']}" for g in desc.get("grid", [])]
        random = [f"{r['name']}={r['spec']}" for r in desc.get("random", [])]
        return cls.make(cfg, desc.get("study"), grid, random, desc.get("samples"), desc.get("seed"),
                        desc.get("metrics"), desc.get("chunk"))


def refusal(i: int, values: dict[str, Any], reason: str) -> ParameterError:
    """The refusal of variant ``i``: its values and the schema's reason."""
    shown = ", ".join(f"{k}={v!r}" for k, v in values.items())
    return ParameterError("", f"variant {i} ({shown}) is refused: {reason}")


def _plain(v: Any) -> Any:
    return list(v) if isinstance(v, tuple) else v
