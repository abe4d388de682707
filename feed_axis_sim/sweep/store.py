"""A sweep's directory (``--out DIR``): its description, its rows as they come, its table.

    DIR/sweep.json        the description: machine, kind, study, grid, random, samples, seed,
                          metrics, the command line and the one that reruns it, the versions,
                          the engine, counts, start and end, whether it is complete
    DIR/config.yaml       the base parameter file (files, --set, --duration applied): the sweep
                          reruns from it and sweep.json alone
    DIR/rows.jsonl        one line per finished variant, appended and flushed as each task
                          returns (an interrupted or killed sweep keeps every line written)
    DIR/results.parquet   the table: variant, the varied parameters, the metrics, status,
    DIR/results.csv       error, wall_s (one row per finished variant, in variant order);
                          the Parquet file carries sweep.json in its schema metadata
    DIR/plots/*.png       metric against one parameter, heat map over two

``--resume DIR`` reads sweep.json and config.yaml, rebuilds the variants and runs those
without a line in rows.jsonl (a row whose task was lost with its worker has none).
"""
from __future__ import annotations

import json
import os
from pathlib import Path
from typing import TYPE_CHECKING, Any, Callable, Iterable, Mapping, Sequence

import yaml

if TYPE_CHECKING:
    import pyarrow as pa

from feed_axis_sim.params import ParameterError
from feed_axis_sim.sweep.tasks import kv_costs

__all__ = ["SweepDir", "table_rows", "write_table", "read_table", "FORMAT"]

FORMAT = "feed_axis_sim.sweep/1"
#: the values of a variant -> the key its kv group shares (:meth:`SweepPlan.group_key`)
GroupKey = Callable[[dict[str, Any]], str]

DESCRIPTION, CONFIG, ROWS, PARQUET, CSV = "sweep.json", "config.yaml", "rows.jsonl", "results.parquet", "results.csv"


def _plain(v: Any) -> Any:
    if isinstance(v, Mapping):
        return {str(k): _plain(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_plain(x) for x in v]
    if hasattr(v, "item") and callable(v.item):      # numpy scalars
        return v.item()
    return v


class SweepDir:
    """The files of one sweep under ``path``."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)

    # --- creation and description -------------------------------------------------------------

    def create(self, description: dict[str, Any], sections: Mapping[str, Any]) -> None:
        """A new sweep directory (refused when ``path`` already holds a sweep)."""
        if (self.path / DESCRIPTION).exists() or (self.path / ROWS).exists():
            raise ParameterError("--out", f"'{self.path}' already holds a sweep: --resume {self.path} "
                                 "completes it, or choose another --out")
        if self.path.exists() and not self.path.is_dir():
            raise ParameterError("--out", f"'{self.path}' is a file")
        self.path.mkdir(parents=True, exist_ok=True)
        text = yaml.safe_dump({"/**": {"ros__parameters": _plain(sections)}}, sort_keys=False)
        (self.path / CONFIG).write_text("# the base parameter file of this sweep (feed-axis-sim sweep)\n" + text)
        (self.path / ROWS).touch()
        self.write_description(description)

    def remove_if_empty(self) -> None:
        """Remove a sweep directory that holds no row yet (its own files only)."""
        if (self.path / ROWS).is_file() and (self.path / ROWS).stat().st_size == 0:
            for name in (DESCRIPTION, CONFIG, ROWS):
                (self.path / name).unlink(missing_ok=True)
            try:
                self.path.rmdir()
            except OSError:                  # something else lives there: leave it
                pass

    def exists(self) -> bool:
        """The directory holds a sweep (its description and its base parameter file)."""
        return (self.path / DESCRIPTION).is_file() and (self.path / CONFIG).is_file()

    @property
    def config_path(self) -> Path:
        """The sweep's base parameter file."""
        return self.path / CONFIG

    def description(self) -> dict[str, Any]:
        """The sweep's description (sweep.json); :class:`ParameterError` when there is none."""
        if not self.exists():
            raise ParameterError("--resume", f"'{self.path}' holds no sweep ({DESCRIPTION} and {CONFIG})")
        desc: dict[str, Any] = json.loads((self.path / DESCRIPTION).read_text())
        if desc.get("format") != FORMAT:
            raise ParameterError("--resume", f"{self.path / DESCRIPTION}: not a {FORMAT} description")
        return desc

    def write_description(self, description: dict[str, Any]) -> None:
        """Replace sweep.json with ``description`` (atomically: written aside, then renamed)."""
        tmp = self.path / (DESCRIPTION + ".tmp")
        tmp.write_text(json.dumps({"format": FORMAT, **_plain(description)}, indent=2, allow_nan=True) + "\n")
        os.replace(tmp, self.path / DESCRIPTION)

    # --- rows -------------------------------------------------------------------------------

    def append(self, rows: Iterable[dict[str, Any]]) -> None:
        """Append finished rows to rows.jsonl and flush them to the disk."""
        lines = "".join(json.dumps(_plain(r), allow_nan=True) + "\n" for r in rows)
        if not lines:
            return
        with open(self.path / ROWS, "a") as f:
            f.write(lines)
            f.flush()
            os.fsync(f.fileno())

    def rows(self) -> dict[int, dict[str, Any]]:
        """Finished rows by variant (a line cut short by a kill is ignored; the last one of a
        variant wins)."""
        out: dict[int, dict[str, Any]] = {}
        p = self.path / ROWS
        if not p.is_file():
            return out
        for line in p.read_text().splitlines():
            try:
                r = json.loads(line)
            except json.JSONDecodeError:
                continue
            if isinstance(r, dict) and isinstance(r.get("variant"), int):
                out[r["variant"]] = r
        return out


def table_rows(names: Sequence[str], rows: Mapping[int, dict[str, Any]], kind: str,
               group_key: GroupKey | None = None) -> list[dict[str, Any]]:
    """The table's rows in variant order: variant, the parameters ``names``, the metrics (in
    first-seen order), status, error, wall_s.

    For ``kind == "kv"`` the cost of a group of variants that differ in kv alone is taken over
    the group's rows that are ok, unless one task computed the whole group (its cost stands,
    bit for bit the study's).
    """
    ordered = [rows[i] for i in sorted(rows)]
    if kind == "kv" and group_key is not None:
        _kv_group_costs(ordered, group_key)
    metric_names: dict[str, None] = {}
    for r in ordered:
        for k in r.get("metrics", {}):
            metric_names.setdefault(k, None)
    out = []
    for r in ordered:
        row: dict[str, Any] = {"variant": r["variant"]}
        row.update({n: r["values"].get(n) for n in names})
        m = r.get("metrics", {})
        row.update({k: m.get(k) for k in metric_names})
        row.update(status=r["status"], error=r.get("error", ""), wall_s=r.get("wall_s"))
        out.append(row)
    return out


def _kv_group_costs(rows: list[dict[str, Any]], group_key: GroupKey) -> None:
    groups: dict[str, list[dict[str, Any]]] = {}
    for r in rows:
        groups.setdefault(group_key(r["values"]), []).append(r)
    for g in groups.values():
        ok = [r for r in g if r["status"] == "ok" and "error_um" in r.get("metrics", {})]
        if not ok or "cost" not in ok[0]["metrics"]:
            continue
        if len(ok) == len(g) and len({r.get("chunk") for r in g}) == 1:
            continue
        costs = kv_costs([r["metrics"]["error_um"] for r in ok], [r["metrics"]["energy_kj"] for r in ok],
                         [r["metrics"]["tau_s"] for r in ok])
        for r, c in zip(ok, costs):
            r["metrics"] = {**r["metrics"], "cost": c}


def _column(values: list[Any]) -> pa.Array:
    import pyarrow as pa
    vals = list(values)
    try:
        return pa.array(vals)
    except (pa.ArrowInvalid, pa.ArrowTypeError):
        return pa.array([None if v is None else json.dumps(v) if isinstance(v, (list, dict)) else str(v)
                         for v in vals])


def write_table(path: str | Path, table: list[dict[str, Any]], description: dict[str, Any],
                columns: Sequence[str] | None = None) -> tuple[Path, Path]:
    """The table as Parquet (sweep.json in its metadata) and CSV; returns both paths."""
    import pyarrow as pa
    import pyarrow.csv as pacsv
    import pyarrow.parquet as pq
    path = Path(path)
    cols = list(columns) if columns is not None else (list(table[0]) if table else ["variant", "status", "error"])
    arrays = {c: _column([r.get(c) for r in table]) for c in cols}
    t = pa.table(arrays)
    t = t.replace_schema_metadata({b"feed_axis_sim.sweep": json.dumps(_plain(description)).encode()})
    pq_path, csv_path = path / PARQUET, path / CSV
    pq.write_table(t, pq_path.with_suffix(".parquet.tmp"))
    os.replace(pq_path.with_suffix(".parquet.tmp"), pq_path)
    # CSV: list-valued parameters (waypoints) as their JSON text; null columns as empty
    csv_cols = {}
    for c in t.column_names:
        col = t[c]
        if pa.types.is_list(col.type) or pa.types.is_large_list(col.type) or pa.types.is_null(col.type):
            col = pa.array([None if v is None else json.dumps(v) for v in col.to_pylist()], type=pa.string())
        csv_cols[c] = col
    pacsv.write_csv(pa.table(csv_cols), csv_path.with_suffix(".csv.tmp"))
    os.replace(csv_path.with_suffix(".csv.tmp"), csv_path)
    return pq_path, csv_path


def read_table(path: str | Path) -> list[dict[str, Any]]:
    """The rows of DIR/results.parquet (or of a .parquet file) as dicts."""
    import pyarrow.parquet as pq
    p = Path(path)
    rows: list[dict[str, Any]] = pq.read_table(p / PARQUET if p.is_dir() else p).to_pylist()
    return rows

