"""``mountopt plot TABLE``: draw a result table (a sweep; more kinds to come).

The kind of table is detected (:func:`table_kind`) and dispatched through
:data:`PLOTTERS`. To add a kind (e.g. Pareto fronts from ``mountopt pareto``): make
:func:`table_kind` recognise it and register ``PLOTTERS["pareto"] = fn`` with the
same signature as :func:`plot_sweep_table`.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import click
import numpy as np
import pandas as pd

from mountopt.cli import main
from mountopt.cli.common import InputFile, check_output_path, plot_path, same_file
from mountopt.errors import MountoptInputError
from mountopt.runs.sweep.recorder import EXACT_FLOATS


def read_any_table(path: str | Path) -> pd.DataFrame:
    """A CSV or Parquet table as pandas reads it (no kind-specific typing).

    A CSV is UTF-8 with or without a byte-order mark (Excel's "CSV UTF-8"), any line
    ends. A file pandas cannot read (not CSV, not UTF-8, not Parquet) is bad input: one
    line naming it.
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in (".csv", ".parquet"):
        raise MountoptInputError(f"TABLE = {path}: must be a .csv or .parquet file")
    try:
        if suffix == ".parquet":
            return pd.read_parquet(path)
        return pd.read_csv(path, keep_default_na=False, na_values=[""],
                           encoding="utf-8-sig", **EXACT_FLOATS)  # a BOM or none
    except ImportError as err:
        raise MountoptInputError(f"TABLE = {path}: reading Parquet needs pyarrow "
                                 f"({err})") from None
    except (ValueError, OSError) as err:  # the file's content, as the reader saw it
        first = str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
        raise MountoptInputError(f"TABLE = {path}: not a readable {suffix[1:]} table "
                                 f"({first})") from None


def table_kind(df: pd.DataFrame, path: str | Path) -> str:
    """``"pareto"`` (a ``pareto_rank`` column or a ``<file>.pareto.json`` sidecar) or
    ``"sweep"`` (a ``point`` and a ``converged`` column)."""
    path = Path(path)
    if "pareto_rank" in df.columns or path.with_name(path.name + ".pareto.json").exists():
        return "pareto"
    if {"point", "converged"} <= set(df.columns):
        return "sweep"
    raise MountoptInputError(f"TABLE = {path}: not a mountopt sweep table (no 'point' and "
                     "'converged' columns)")


def plot_sweep_table(df: pd.DataFrame, path: Path, x: str | None, y: str | None,
                     z: str | None, where: dict[str, float], out: Path) -> None:
    """Contour (``x``, ``y``, ``z``) or lines (``x``, ``z``) of a sweep table."""
    from mountopt.plotting.sweep import input_columns, plot_sweep
    from mountopt.runs.sweep.recorder import typed

    df = typed(df)
    inputs = input_columns(df)
    metrics = [c for c in df.columns[df.columns.get_loc("converged"):]
               if c not in ("converged", "message")]
    if x is None or z is None:
        raise MountoptInputError("mountopt plot: a sweep table needs --x and --z (and --y for "
                         "a contour)")
    for option, col, allowed in (("--x", x, inputs), ("--y", y, inputs),
                                 ("--z", z, metrics)):
        if col is not None and col not in allowed:
            kind = "input" if option != "--z" else "metric"
            raise MountoptInputError(f"{option} {col}: not {'an' if kind == 'input' else 'a'} "
                                     f"{kind} column of {path.name}; {kind} columns: "
                                     + ", ".join(allowed))
    if y is not None and y == x:
        raise MountoptInputError(f"--y {y}: must differ from --x")
    df = _select(df, where, inputs, path)
    plot_sweep(df, x, z, y=y, path=out)


def _select(df: pd.DataFrame, where: dict[str, float], inputs: list[str],
            path: Path) -> pd.DataFrame:
    for col, value in where.items():
        if col not in inputs:
            raise MountoptInputError(f"--where {col}: not an input column of {path.name}; input "
                             "columns: " + ", ".join(inputs))
        keep = np.isclose(df[col].to_numpy(float), value, rtol=1e-9, atol=0)
        if not keep.any():
            have = ", ".join(f"{v:.6g}" for v in np.unique(df[col])[:12])
            raise MountoptInputError(f"--where {col}={value:g}: no such value; the table has "
                             f"{have}")
        df = df[keep]
    return df


#: Plot functions by table kind (see the module docstring to add one).
def plot_pareto_table(df: pd.DataFrame, path: Path, x, y, z, where, out_path: Path) -> None:
    """A ``mountopt pareto`` table: the front with the ends and the paper design."""
    from mountopt.plotting.pareto import plot_pareto

    if any(v is not None for v in (x, y, z)) or where:
        raise MountoptInputError("--x/--y/--z/--where: not used for Pareto tables (the first two "
                         "objectives are plotted)")
    plot_pareto(df, out_path)


PLOTTERS: dict[str, Callable[..., None]] = {"sweep": plot_sweep_table,
                                            "pareto": plot_pareto_table}


def parse_where(text: str) -> tuple[str, float]:
    col, sep, value = text.partition("=")
    try:
        if not sep:
            raise ValueError
        return col.strip(), float(value)
    except ValueError:
        raise MountoptInputError(f"--where {text!r}: must be COLUMN=NUMBER, e.g. "
                         "speed_rpm=3000") from None


@main.command("plot")
@click.argument("table", type=InputFile())
@click.option("--x", "x", default=None, metavar="COLUMN", help="Input column on the x axis.")
@click.option("--y", "y", default=None, metavar="COLUMN",
              help="Second input column: draw a contour map instead of lines.")
@click.option("--z", "z", default=None, metavar="METRIC", help="Metric to draw.")
@click.option("--where", "wheres", multiple=True, metavar="COLUMN=VALUE",
              help="Keep only the rows with this input value (repeatable).")
@click.option("--out", default=None, type=plot_path(), metavar="FILE.png",
              help="Image to write (default: TABLE with the extension .png).")
def plot_cmd(table, x, y, z, wheres, out):
    """Plot a sweep table (contour over --x and --y, or lines against --x) or a front."""
    path = Path(table)
    out_path = Path(out) if out else path.with_suffix(".png")
    if not out:
        check_output_path(str(out_path), "--out (default: TABLE as .png)")
        if same_file(out_path, path):  # TABLE.png a link to TABLE (an explicit --out:
            # check_file_collisions, before this runs)
            raise MountoptInputError(f"--out (default: TABLE as .png) = {out_path}: is "
                                     f"the input TABLE ({path}); writing it would destroy the "
                                     "input: give another file name with --out")
    where = dict(parse_where(w) for w in wheres)
    df = read_any_table(path)
    kind = table_kind(df, path)
    if kind not in PLOTTERS:
        raise MountoptInputError(f"TABLE {path.name}: plotting {kind} tables is not "
                                 "available yet")
    PLOTTERS[kind](df, path, x, y, z, where, out_path)
    click.echo(f"wrote {out_path}")
