"""Recording a sweep's rows as they finish, so an interrupted sweep resumes.

The table goes to ``--out``: CSV (``.csv``) or Parquet (``.parquet``), chosen by the
file extension. Beside it, ``<out>.plan.json`` holds the plan (engine, points,
chunks, columns) and its hash. Starting a sweep whose ``--out`` exists reads the
sidecar: the same plan resumes (points already in the table are skipped, never
written twice); a different plan is refused with a one-line error.

* CSV: each row is appended and flushed as soon as it is solved. A row cut short by
  a kill is dropped on resume. Empty cells are missing values: an unconverged point
  has empty metric cells (``converged`` is ``False``), never a number.
* Parquet cannot be appended to, so the whole file is rewritten (to a temporary
  file, then renamed over the old one) after every finished chunk and when a run
  stops on an exception; a kill loses at most the chunk in progress. Missing
  metrics are nulls.

When the sweep completes the table is rewritten once more, sorted by ``point``.
"""

from __future__ import annotations

import csv
import json
import math
import os
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from .plan import SweepPlan

FORMATS = {".csv": "csv", ".parquet": "parquet"}
INT_COLUMNS = ("point", "iterations")
BOOL_COLUMNS = ("converged",)
STR_COLUMNS = ("message",)
#: read_csv parses floats exactly by default from pandas 3 on; before, ask for it.
EXACT_FLOATS = {} if int(pd.__version__.split(".")[0]) >= 3 else {
    "float_precision": "round_trip"}


def sidecar_path(path: str | Path) -> Path:
    path = Path(path)
    return path.with_name(path.name + ".plan.json")


def table_format(path: str | Path) -> str:
    """``"csv"`` or ``"parquet"`` by extension, else a one-line ValueError."""
    suffix = Path(path).suffix.lower()
    if suffix not in FORMATS:
        raise ValueError(f"--out {str(path)!r}: must end with .csv or .parquet")
    return FORMATS[suffix]


def typed(df: pd.DataFrame) -> pd.DataFrame:
    """A sweep table with its column types: ints, bools, text, the rest float64."""
    df = df.copy()
    for col in df.columns:
        if col in INT_COLUMNS:
            df[col] = df[col].astype("int64")
        elif col in BOOL_COLUMNS:
            df[col] = df[col].map(_as_bool).astype(bool)
        elif col in STR_COLUMNS:
            df[col] = df[col].fillna("").astype(str)
        else:
            df[col] = pd.to_numeric(df[col], errors="raise").astype("float64")
    return df.reset_index(drop=True)


def _as_bool(v: Any) -> bool:
    if isinstance(v, str):
        return v.strip().lower() == "true"
    return bool(v)


def read_table(path: str | Path) -> pd.DataFrame:
    """A sweep table from CSV or Parquet, with :func:`typed` column types."""
    path = Path(path)
    if table_format(path) == "parquet":
        df = pd.read_parquet(path)
    else:
        df = pd.read_csv(path, dtype={"message": str}, keep_default_na=False,
                         na_values=[""], **EXACT_FLOATS)
    return typed(df)


# -- recorders -------------------------------------------------------------------------
class MemoryRecorder:
    """Rows kept in memory only (``out=None``)."""

    def __init__(self, plan: SweepPlan):
        self.plan = plan
        self.rows: dict[int, dict] = {}
        self.skipped = 0

    @property
    def done_points(self) -> set[int]:
        return set(self.rows)

    def add(self, rows: list[dict], chunk_done: bool) -> list[dict]:
        """Record rows of points not yet recorded; returns those that were new."""
        new = [r for r in rows if r["point"] not in self.rows]
        for r in new:
            self.rows[r["point"]] = r
        return new

    def frame(self) -> pd.DataFrame:
        rows = [self.rows[k] for k in sorted(self.rows)]
        return typed(pd.DataFrame(rows, columns=self.plan.columns))

    def finish(self) -> pd.DataFrame:
        return self.frame()

    def close(self) -> None:
        pass


class FileRecorder(MemoryRecorder):
    """Rows written to ``path`` as they finish; resumes from an existing file."""

    def __init__(self, plan: SweepPlan, path: str | Path):
        super().__init__(plan)
        self.path = Path(path)
        self.format = table_format(self.path)
        if self.format == "parquet":
            try:
                import pyarrow  # noqa: F401
            except ImportError:
                raise ValueError(f"--out {str(path)!r}: Parquet needs pyarrow "
                                 "(pip install 'mountopt[parquet]')") from None
        self.sidecar = sidecar_path(self.path)
        self._file = None
        self._writer = None
        self._dirty = False
        if self.path.exists():
            self._check_plan()
            self._load()
        else:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._write_sidecar()
            if self.format == "csv":
                with open(self.path, "w", newline="") as f:
                    csv.writer(f, lineterminator="\n").writerow(self.plan.columns)
        self.skipped = len(self.rows)
        if self.format == "csv":
            self._file = open(self.path, "a", newline="")
            self._writer = csv.writer(self._file, lineterminator="\n")

    # -- resume ------------------------------------------------------------------------
    def _check_plan(self) -> None:
        name = str(self.path)
        try:
            stored = json.loads(self.sidecar.read_text())
        except FileNotFoundError:
            raise ValueError(
                f"--out {name!r}: exists but has no {self.sidecar.name}, so it is not a "
                "sweep this command can resume; delete it or choose another --out"
            ) from None
        except (OSError, json.JSONDecodeError) as err:
            raise ValueError(f"{self.sidecar}: unreadable plan file ({err}); delete it "
                             f"and {name} or choose another --out") from None
        if stored.get("plan_hash") == self.plan.plan_hash():
            return
        mine = self.plan.part_hashes()
        theirs = stored.get("part_hashes", {})
        differ = [k for k in mine if theirs.get(k) != mine[k]] or ["format"]
        raise ValueError(
            f"--out {name!r}: holds a different sweep ({', '.join(differ)} differ from "
            f"this command's); delete it and {self.sidecar.name} to start again, or "
            "choose another --out")

    def _load(self) -> None:
        if self.format == "csv":
            self._repair_csv()
        try:
            df = read_table(self.path)
        except Exception as err:  # noqa: BLE001 - any unreadable table: one line
            msg = " ".join(str(err).split())[:160]
            raise ValueError(f"--out {str(self.path)!r}: cannot read the existing table "
                             f"({msg}); delete it to start again") from None
        if list(df.columns) != self.plan.columns:
            raise ValueError(f"--out {str(self.path)!r}: its columns differ from this "
                             "sweep's; delete it to start again, or choose another --out")
        df = df[(df["point"] >= 0) & (df["point"] < self.plan.n_points)]
        df = df.drop_duplicates("point", keep="first")
        for row in df.to_dict("records"):
            self.rows[int(row["point"])] = row

    def _repair_csv(self) -> None:
        """Drop a last line cut short by a kill (a CSV row ends with a newline)."""
        data = self.path.read_bytes()
        if data.endswith(b"\n"):
            return
        cut = data.rfind(b"\n")
        if cut < 0:  # not even a whole header: start the file again
            with open(self.path, "w", newline="") as f:
                csv.writer(f, lineterminator="\n").writerow(self.plan.columns)
            return
        with open(self.path, "r+b") as f:
            f.truncate(cut + 1)

    def _write_sidecar(self) -> None:
        data = {"plan_hash": self.plan.plan_hash(), "part_hashes": self.plan.part_hashes(),
                **self.plan.describe()}
        _atomic_write_text(self.sidecar, json.dumps(data, indent=1))

    # -- recording -----------------------------------------------------------------------
    def add(self, rows: list[dict], chunk_done: bool) -> list[dict]:
        new = super().add(rows, chunk_done)
        if self.format == "csv":
            for r in new:
                self._writer.writerow([_cell(r.get(c)) for c in self.plan.columns])
            if new:
                self._file.flush()
                os.fsync(self._file.fileno())
        else:
            self._dirty = self._dirty or bool(new)
            if chunk_done and self._dirty:
                self._rewrite()
        return new

    def _rewrite(self) -> None:
        df = self.frame()
        tmp = self.path.with_name(self.path.name + ".tmp")
        if self.format == "csv":
            with open(tmp, "w", newline="") as f:
                w = csv.writer(f, lineterminator="\n")
                w.writerow(self.plan.columns)
                for rec in df.to_dict("records"):
                    w.writerow([_cell(rec[c]) for c in self.plan.columns])
                f.flush()
                os.fsync(f.fileno())
        else:
            df.to_parquet(tmp, index=False)
        os.replace(tmp, self.path)
        self._dirty = False

    def finish(self) -> pd.DataFrame:
        """Close the file, rewrite it sorted by point, and return the table as read."""
        self.close()
        self._rewrite()
        return read_table(self.path)

    def close(self) -> None:
        """Close the CSV; for Parquet, write rows of an unfinished chunk (a crash)."""
        if self._file is not None:
            self._file.close()
            self._file = None
        if self._dirty:
            self._rewrite()


def open_recorder(plan: SweepPlan, out: str | Path | None) -> MemoryRecorder:
    """The recorder for ``out`` (``None``: in memory only)."""
    return MemoryRecorder(plan) if out is None else FileRecorder(plan, out)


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
