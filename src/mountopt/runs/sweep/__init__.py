"""Parameter sweeps into pandas tables, on one machine or a Dask cluster.

Plan (:mod:`.plan`: points, chunks, validation) -> runner (:mod:`.runner`: serial,
local processes or Dask; warm starts within a chunk) -> recorder (:mod:`.recorder`:
CSV or Parquet, row by row, resumable). Usage and file format: ``docs/sweeps.md``.
"""

from mountopt.runs.sweep.plan import (
           SweepPlan,
           make_plan,
           metric_columns,
           parse_sample,
           sweepable_keys,
)
from mountopt.runs.sweep.recorder import read_table, sidecar_path
from mountopt.runs.sweep.run import sweep

__all__ = ["SweepPlan", "make_plan", "metric_columns", "parse_sample", "read_table",
           "sidecar_path", "sweep", "sweepable_keys"]
