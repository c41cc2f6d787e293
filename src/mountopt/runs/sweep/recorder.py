"""Recording a run's rows as they finish, so an interrupted run resumes.

Sweeps and Pareto fronts share this recorder: it is generic over the table's columns
and its plan (a :class:`TableSpec`: column names and types, the plan's hash and the
description stored beside the table). The table goes to ``--out``: CSV (``.csv``) or
Parquet (``.parquet``), chosen by the file extension. Beside it, ``<out>.plan.json``
holds the plan and its hash, and ``<out>.lock`` is held for the whole run
(:mod:`.lock`: a second run on the same ``--out`` is refused, naming the holder).
Starting a run whose ``--out`` exists reads the sidecar: the same plan resumes
(points already in the table are skipped, never written twice); a different plan is
refused with a one-line error naming what differs. ``retry_failed=True``
(``--retry-failed``) drops the unconverged rows first, so those points are solved
again.

* CSV: each row is appended and flushed as soon as it is solved. A row cut short by
  a kill is dropped on resume. Empty cells are missing values: an unconverged point
  has empty metric cells (``converged`` is ``False``), never a number.
* Parquet cannot be appended to, so the whole file is rewritten (to a temporary
  file, then renamed over the old one) after every finished chunk and when a run
  stops on an exception; a kill loses at most the chunk in progress. Missing
  metrics are nulls.

When the run completes the table is rewritten once more, sorted by ``point``.
"""

from __future__ import annotations

import csv
import json
import math
import os
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from mountopt.errors import MountoptInputError
from mountopt.runs.sweep.lock import TableLock
from mountopt.runs.sweep.plan import SweepPlan

FORMATS = {".csv": "csv", ".parquet": "parquet"}
INT_COLUMNS = ("point", "iterations")
BOOL_COLUMNS = ("converged",)
STR_COLUMNS = ("message",)
#: read_csv parses floats exactly by default from pandas 3 on; before, ask for it.
EXACT_FLOATS = {} if int(pd.__version__.split(".")[0]) >= 3 else {
    "float_precision": "round_trip"}


@dataclass(frozen=True)
class TableSpec:
    """What a recorder needs to know of a run's table.

    Attributes
    ----------
    columns
        Every column, in order; ``point`` (0 .. n_points - 1) and ``converged`` among
        them.
    plan_hash, part_hashes
        Hash of the whole plan, and of each part (to say what differs on a resume).
    description
        JSON-able plan, stored in the sidecar ``<out>.plan.json``.
    n_points
        Number of points of the plan.
    kind
        What the table holds, for messages (``sweep``, ``Pareto run``).
    int_columns, bool_columns, str_columns
        Column types; every other column is float64.
    derived
        Columns computed from the whole table when the run finishes (blank before).
    lazy
        Write nothing before the first row (a run that may still refuse its input).
    """

    columns: list[str]
    plan_hash: str
    part_hashes: dict[str, str]
    description: dict[str, Any]
    n_points: int
    kind: str = "sweep"
    int_columns: tuple[str, ...] = INT_COLUMNS
    bool_columns: tuple[str, ...] = BOOL_COLUMNS
    str_columns: tuple[str, ...] = STR_COLUMNS
    derived: tuple[str, ...] = field(default=())
    lazy: bool = False


def sweep_spec(plan: SweepPlan) -> TableSpec:
    """The table of a sweep plan."""
    return TableSpec(columns=plan.columns, plan_hash=plan.plan_hash(),
                     part_hashes=plan.part_hashes(), description=plan.describe(),
                     n_points=plan.n_points)


def sidecar_path(path: str | Path) -> Path:
    path = Path(path)
    return path.with_name(path.name + ".plan.json")


def table_format(path: str | Path, option: str = "--out") -> str:
    """``"csv"`` or ``"parquet"`` by extension, else a one-line MountoptInputError."""
    suffix = Path(path).suffix.lower()
    if suffix not in FORMATS:
        raise MountoptInputError(f"{option} {str(path)!r}: must end with .csv or .parquet")
    return FORMATS[suffix]


def parse_bool(v: Any) -> bool:
    """A table cell as a bool: ``True``/``False`` (any case) or a bool."""
    if isinstance(v, str):
        return v.strip().lower() == "true"
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return False
    return bool(v)


def typed(df: pd.DataFrame, spec: TableSpec | None = None) -> pd.DataFrame:
    """A table with its column types: ints, bools, text, the rest float64.

    A derived column (``spec.derived``) with missing cells (a run not finished) is
    left as it is.
    """
    ints = spec.int_columns if spec else INT_COLUMNS
    bools = spec.bool_columns if spec else BOOL_COLUMNS
    strs = spec.str_columns if spec else STR_COLUMNS
    derived = spec.derived if spec else ()
    df = df.copy()
    for col in df.columns:
        if col in derived and df[col].isna().any():
            continue
        if col in ints:
            df[col] = df[col].astype("int64")
        elif col in bools:
            df[col] = df[col].map(parse_bool).astype(bool)
        elif col in strs:
            df[col] = df[col].astype(object).where(df[col].notna(), "").astype(str)
        else:
            df[col] = pd.to_numeric(df[col], errors="raise").astype("float64")
    return df.reset_index(drop=True)


def read_table(path: str | Path, spec: TableSpec | None = None) -> pd.DataFrame:
    """A sweep (or Pareto) table from CSV or Parquet, with :func:`typed` column types."""
    path = Path(path)
    strs = spec.str_columns if spec else STR_COLUMNS
    if table_format(path) == "parquet":
        df = pd.read_parquet(path)
    else:
        df = pd.read_csv(path, dtype={c: str for c in strs}, keep_default_na=False,
                         na_values=[""], **EXACT_FLOATS)
    return typed(df, spec)


# -- recorders -------------------------------------------------------------------------
class MemoryRecorder:
    """Rows kept in memory only (``out=None``)."""

    def __init__(self, spec: TableSpec):
        self.spec = spec
        self.rows: dict[int, dict] = {}
        self.skipped = 0
        self.retried = 0

    @property
    def done_points(self) -> set[int]:
        return set(self.rows)

    def done(self, point: int) -> bool:
        return point in self.rows

    def add(self, rows: list[dict], chunk_done: bool = True) -> list[dict]:
        """Record rows of points not yet recorded; returns those that were new."""
        new = [r for r in rows if r["point"] not in self.rows]
        for r in new:
            self.rows[r["point"]] = r
        return new

    def frame(self) -> pd.DataFrame:
        rows = [self.rows[k] for k in sorted(self.rows)]
        return typed(pd.DataFrame(rows, columns=self.spec.columns), self.spec)

    def finish(self, complete: Callable[[pd.DataFrame], pd.DataFrame] | None = None
               ) -> pd.DataFrame:
        """The table sorted by point; ``complete`` fills the derived columns."""
        df = self.frame()
        return df if complete is None else typed(complete(df), self.spec)

    def close(self) -> None:
        pass


class FileRecorder(MemoryRecorder):
    """Rows written to ``path`` as they finish; resumes from an existing file.

    Takes the table's lock first (released by :meth:`close`), so that nothing is read
    or written while another run holds it.
    """

    def __init__(self, spec: TableSpec, path: str | Path, retry_failed: bool = False):
        super().__init__(spec)
        self.path = Path(path)
        self.format = table_format(self.path)
        if self.format == "parquet":
            try:
                import pyarrow  # noqa: F401
            except ImportError:
                raise MountoptInputError(f"--out {str(path)!r}: Parquet needs pyarrow "
                                         "(pip install 'mountopt[parquet]')") from None
        self.sidecar = sidecar_path(self.path)
        self._file = None
        self._writer = None
        self._dirty = False
        self._started = False
        self.lock = TableLock(self.path).acquire()
        try:
            if self.path.exists():
                self._check_plan()
                self._load()
                self._started = True
                if retry_failed:
                    self._drop_failed()
            elif not spec.lazy:
                self._start()
        except BaseException:
            self.lock.release()
            raise
        self.skipped = len(self.rows)

    # -- resume ------------------------------------------------------------------------
    def _check_plan(self) -> None:
        name = str(self.path)
        try:
            stored = json.loads(self.sidecar.read_text())
        except FileNotFoundError:
            raise MountoptInputError(
                f"--out {name!r}: exists but has no {self.sidecar.name}, so it is not a "
                f"{self.spec.kind} this command can resume; delete it or choose another "
                "--out") from None
        except (OSError, json.JSONDecodeError) as err:
            raise MountoptInputError(
                f"{self.sidecar}: unreadable plan file ({' '.join(str(err).split())}); "
                f"delete it and {name} or choose another --out") from None
        if stored.get("plan_hash") == self.spec.plan_hash:
            return
        mine = self.spec.part_hashes
        theirs = stored.get("part_hashes", {})
        differ = [k for k in mine if theirs.get(k) != mine[k]] or ["format"]
        raise MountoptInputError(
            f"--out {name!r}: holds a different {self.spec.kind} ({', '.join(differ)} "
            f"differ from this command's); delete it and {self.sidecar.name} to start "
            "again, or choose another --out")

    def _load(self) -> None:
        if self.format == "csv":
            self._repair_csv()
        try:
            df = read_table(self.path, self.spec)
        except Exception as err:  # noqa: BLE001 - any unreadable table: one line
            msg = " ".join(str(err).split())[:160]
            raise MountoptInputError(
                f"--out {str(self.path)!r}: cannot read the existing table ({msg}); "
                "delete it to start again") from None
        if list(df.columns) != self.spec.columns:
            raise MountoptInputError(
                f"--out {str(self.path)!r}: its columns differ from this "
                f"{self.spec.kind}'s; delete it to start again, or choose another --out")
        df = df[(df["point"] >= 0) & (df["point"] < self.spec.n_points)]
        df = df.drop_duplicates("point", keep="first")
        for row in df.to_dict("records"):
            for col in self.spec.derived:  # recomputed when the run finishes
                row[col] = None
            self.rows[int(row["point"])] = row

    def _drop_failed(self) -> None:
        """``--retry-failed``: forget the unconverged rows (rewriting the table without
        them at once, so that a kill now cannot bring them back)."""
        failed = [p for p, r in self.rows.items() if not parse_bool(r["converged"])]
        for p in failed:
            del self.rows[p]
        self.retried = len(failed)
        if failed:
            self._rewrite()

    def _repair_csv(self) -> None:
        """Drop a last line cut short by a kill (a CSV row ends with a newline)."""
        data = self.path.read_bytes()
        if data.endswith(b"\n"):
            return
        cut = data.rfind(b"\n")
        if cut < 0:  # not even a whole header: start the file again
            self._write_header(self.path)
            return
        with open(self.path, "r+b") as f:
            f.truncate(cut + 1)

    def _write_header(self, path: Path) -> None:
        with open(path, "w", newline="") as f:
            csv.writer(f, lineterminator="\n").writerow(self.spec.columns)

    def _start(self) -> None:
        """Create the sidecar and (CSV) the table's header."""
        self.path.parent.mkdir(parents=True, exist_ok=True)
        data = {"plan_hash": self.spec.plan_hash, "part_hashes": self.spec.part_hashes,
                **self.spec.description}
        _atomic_write_text(self.sidecar, json.dumps(data, indent=1))
        if self.format == "csv":
            self._write_header(self.path)
        self._started = True

    # -- recording -----------------------------------------------------------------------
    def add(self, rows: list[dict], chunk_done: bool = True) -> list[dict]:
        new = super().add(rows, chunk_done)
        if new and not self._started:
            self._start()
        if self.format == "csv":
            if new:
                if self._file is None:
                    self._file = open(self.path, "a", newline="")
                    self._writer = csv.writer(self._file, lineterminator="\n")
                for r in new:
                    self._writer.writerow([_cell(r.get(c)) for c in self.spec.columns])
                self._file.flush()
                os.fsync(self._file.fileno())
        else:
            self._dirty = self._dirty or bool(new)
            if chunk_done and self._dirty:
                self._rewrite()
        return new

    def _rewrite(self, df: pd.DataFrame | None = None) -> None:
        if self._file is not None:  # appends after a rewrite must go to the new file
            self._file.close()
            self._file = None
        df = self.frame() if df is None else df
        tmp = self.path.with_name(self.path.name + ".tmp")
        if self.format == "csv":
            with open(tmp, "w", newline="") as f:
                w = csv.writer(f, lineterminator="\n")
                w.writerow(self.spec.columns)
                for rec in df.to_dict("records"):
                    w.writerow([_cell(rec[c]) for c in self.spec.columns])
                f.flush()
                os.fsync(f.fileno())
        else:
            df.to_parquet(tmp, index=False)
        os.replace(tmp, self.path)
        self._dirty = False

    def finish(self, complete: Callable[[pd.DataFrame], pd.DataFrame] | None = None
               ) -> pd.DataFrame:
        """Rewrite the table sorted by point (``complete`` fills the derived columns),
        release the lock, and return the table as read back."""
        try:
            if self._file is not None:
                self._file.close()
                self._file = None
            if not self._started:
                self._start()
            self._rewrite(super().finish(complete))
            return read_table(self.path, self.spec)
        finally:
            self.close()

    def close(self) -> None:
        """Close the CSV; for Parquet, write rows of an unfinished chunk (a crash).
        Release the lock."""
        try:
            if self._file is not None:
                self._file.close()
                self._file = None
            if self._dirty:
                self._rewrite()
        finally:
            self.lock.release()


def open_recorder(plan: SweepPlan | TableSpec, out: str | Path | None,
                  retry_failed: bool = False) -> MemoryRecorder:
    """The recorder for ``out`` (``None``: in memory only)."""
    spec = plan if isinstance(plan, TableSpec) else sweep_spec(plan)
    if out is None:
        return MemoryRecorder(spec)
    return FileRecorder(spec, out, retry_failed=retry_failed)


def _cell(v: Any) -> str:
    """One CSV cell: exact (round-trip) floats; missing values as an empty cell."""
    if v is None:
        return ""
    if isinstance(v, (bool, np.bool_)):
        return "True" if v else "False"
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if isinstance(v, (float, np.floating)):
        return "" if math.isnan(v) else repr(float(v))
    return str(v)


def _atomic_write_text(path: Path, text: str) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(text)
    os.replace(tmp, path)
