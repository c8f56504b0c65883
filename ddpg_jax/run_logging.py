"""Per-epoch records of a training run: ``metrics.csv`` and TensorBoard scalars.

A record is a flat dict: ``epoch``, ``env_steps``, ``episodes``, ``updates``
(ints), the timing columns (seconds; :data:`TIMING_COLUMNS`), the epoch's
training metrics (``rollout/*``, ``loss/*``, ``q/*``, ``health/*``, ...) and the
evaluation's (``test/*``). Floats are written with ``repr``, so that a float32
metric read back from the CSV is the exact value logged: two runs can be
compared bit for bit, timing columns aside.
"""

from __future__ import annotations

import csv
import math
import os
from pathlib import Path

# Columns that depend on the machine's speed, not on the computation.
TIMING_COLUMNS = (
    "wall_time",
    "compile_seconds",
    "epoch_seconds",
    "eval_seconds",
    "env_steps_per_s",
)
LEADING_COLUMNS = ("epoch", "env_steps", "episodes", "updates", *TIMING_COLUMNS)


def format_value(value) -> str:
    if isinstance(value, bool):
        return str(int(value))
    if isinstance(value, int):
        return str(value)
    return repr(float(value))


def read_metrics_csv(path: str | Path) -> list[dict[str, str]]:
    """The rows of a metrics.csv as dicts of strings ([] if the file does not exist)."""
    path = Path(path)
    if not path.exists():
        return []
    with path.open(newline="") as f:
        return list(csv.DictReader(f))


class MetricsCSV:
    """metrics.csv: one row per epoch, appended and flushed as epochs end.

    The header is fixed by the first row written (or by the existing file), so
    a resumed run appends rows in the same columns.
    """

    def __init__(self, path: str | Path):
        self.path = Path(path)
        self._header: list[str] | None = None
        if self.path.exists():
            with self.path.open(newline="") as f:
                self._header = next(csv.reader(f), None)

    def rows(self) -> list[dict[str, str]]:
        return read_metrics_csv(self.path)

    def truncate_after(self, epoch: int) -> int:
        """Drops rows past ``epoch`` (logged after the last checkpoint); returns how many."""
        rows = self.rows()
        keep = [row for row in rows if int(row["epoch"]) <= epoch]
        if len(keep) < len(rows):
            tmp = self.path.with_name(self.path.name + ".tmp")
            with tmp.open("w", newline="") as f:
                writer = csv.DictWriter(f, fieldnames=self._header)
                writer.writeheader()
                writer.writerows(keep)
            os.replace(tmp, self.path)
        return len(rows) - len(keep)

    def append(self, record: dict) -> None:
        new_file = self._header is None
        if new_file:
            rest = sorted(k for k in record if k not in LEADING_COLUMNS)
            self._header = [k for k in LEADING_COLUMNS if k in record] + rest
        with self.path.open("a", newline="") as f:
            writer = csv.DictWriter(f, fieldnames=self._header, extrasaction="ignore", restval="")
            if new_file:
                writer.writeheader()
            writer.writerow({k: format_value(v) for k, v in record.items()})
            f.flush()
            os.fsync(f.fileno())


class TensorBoardLog:
    """TensorBoard scalars of each record, at global step = env steps.

    ``purge_step``: on resume, events of a previous process at or past this
    step (logged after its last checkpoint) are hidden by TensorBoard.
    """

    def __init__(self, logdir: str | Path, *, purge_step: int | None = None):
        from tensorboardX import SummaryWriter

        self._writer = SummaryWriter(logdir=str(logdir), purge_step=purge_step)

    def write(self, record: dict) -> None:
        step = int(record["env_steps"])
        for name, value in record.items():
            if name in ("epoch", "env_steps") or not isinstance(value, (int, float)):
                continue
            if math.isfinite(value):
                tag = f"time/{name}" if name in TIMING_COLUMNS else name
                self._writer.add_scalar(tag, value, global_step=step)
        self._writer.add_scalar("counters/epoch", record["epoch"], global_step=step)
        self._writer.flush()

    def close(self) -> None:
        self._writer.close()
