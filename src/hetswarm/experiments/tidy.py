"""Tidy CSV results: one row per episode, written atomically per finished condition (resume)."""

from __future__ import annotations

import csv
import io
import math
from pathlib import Path

import numpy as np

from hetswarm.errors import UserError
from hetswarm.io import write_text
from hetswarm.seeds import seed_label

# condition columns, then the episode and its metrics (§6)
COLUMNS = (
    "experiment", "condition", "arena", "n_robots", "counts", "r_dist", "controller", "regulator", "period",
    "duration", "repetition", "episode_seed", "fitness", "fitness_g0", "fitness_g1", "order", "order_g0", "order_g1",
)
INTEGER = ("n_robots", "repetition")
NUMERIC = ("r_dist", "period", "duration", "fitness", "fitness_g0", "fitness_g1",
           "order", "order_g0", "order_g1")


def episode_rows(cond, duration: float, seeds, result) -> list[dict]:
    """The rows of one condition's batch: every condition column, the seed, and the §6 metrics."""
    rows = []
    for rep, seed in enumerate(seeds):
        rows.append({
            "experiment": cond.experiment, "condition": cond.name, "arena": cond.arena,
            "n_robots": cond.n_robots, "counts": cond.counts_label, "r_dist": cond.r_dist,
            "controller": cond.controller, "regulator": cond.regulator, "period": cond.period,
            "duration": duration, "repetition": rep, "episode_seed": seed_label(seed),
            "fitness": result.fitness[rep], "fitness_g0": result.group_fitness[rep, 0],
            "fitness_g1": result.group_fitness[rep, 1], "order": result.order[rep],
            "order_g0": result.group_order[rep, 0], "order_g1": result.group_order[rep, 1],
        })
    return rows


def _cell(value) -> str:
    if isinstance(value, (float, np.floating)):
        return "nan" if math.isnan(value) else repr(float(value))  # repr: round-trips exactly
    return str(value)


def write_rows(path, rows: list[dict]) -> None:
    """Write `rows` as a CSV with COLUMNS, atomically."""
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(COLUMNS)
    for row in rows:
        writer.writerow([_cell(row[c]) for c in COLUMNS])
    write_text(path, buf.getvalue())


def read_rows(path) -> list[dict]:
    """The rows of a tidy CSV (counts of robots and repetitions as int, metrics as float), or [] if there is no file."""
    path = Path(path)
    if not path.is_file():
        return []
    with path.open(newline="", encoding="utf-8") as handle:
        reader = csv.DictReader(handle)
        if tuple(reader.fieldnames or ()) != COLUMNS:
            raise UserError(f"{str(path)!r} is not a hetswarm episode table (columns {reader.fieldnames})")
        rows = list(reader)
    for row in rows:
        for c in NUMERIC:
            row[c] = float(row[c])
        for c in INTEGER:
            row[c] = int(row[c])
    return rows


def finished(rows: list[dict], cond, seeds) -> list[dict] | None:
    """The rows of `cond` if all its episodes are there with the expected seeds, else None (resume)."""
    mine = sorted((r for r in rows if r["condition"] == cond.name), key=lambda r: r["repetition"])
    if [r["episode_seed"] for r in mine] != [seed_label(s) for s in seeds]:
        return None
    return mine


def column(rows: list[dict], name: str, **where) -> np.ndarray:
    """The values of `name` over the rows matching every `column=value` of `where`."""
    return np.array([r[name] for r in rows if all(r[k] == v for k, v in where.items())], dtype=np.float64)


def markdown_table(header: list[str], body: list[list[str]]) -> str:
    """A GitHub-flavoured Markdown table."""
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    lines += ["| " + " | ".join(str(c) for c in row) + " |" for row in body]
    return "\n".join(lines) + "\n"


def write_csv_table(path, header: list[str], body: list[list]) -> None:
    """A summary table as CSV, atomically."""
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(header)
    for row in body:
        writer.writerow([_cell(c) for c in row])
    write_text(path, buf.getvalue())
