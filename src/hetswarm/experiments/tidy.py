"""Tidy CSV results: one row per episode, written atomically per finished condition (resume)."""

from __future__ import annotations

import csv
import io
import itertools
import math
import re
from pathlib import Path

import numpy as np

from hetswarm.errors import UserError
from hetswarm.io import read_text, write_text
from hetswarm.seeds import seed_label

# condition columns, then the episode and its metrics (§6)
COLUMNS = (
    "experiment",
    "condition",
    "arena",
    "n_robots",
    "counts",
    "r_dist",
    "controller",
    "regulator",
    "period",
    "duration",
    "repetition",
    "episode_seed",
    "fitness_name",
    "model",
    "engine",
    "fitness",
    "fitness_g0",
    "fitness_g1",
    "order",
    "order_g0",
    "order_g1",
)
INTEGER = ("n_robots", "repetition")
NUMERIC = ("r_dist", "period", "duration", "fitness", "fitness_g0", "fitness_g1", "order", "order_g0", "order_g1")
UNIT = ("fitness", "order")  # §6: always defined, in [0, 1]
GROUP_UNIT = ("fitness_g0", "fitness_g1", "order_g0", "order_g1")  # in [0, 1], NaN for an empty group
MAY_BE_NAN = GROUP_UNIT + ("period",)  # period: adaptive controllers only
# built-in fitness in [0, 1] (docs/tasks.md); a plugin's may have any range
BOUNDED_FITNESS = ("light", "flocking", "aggregation", "dispersion", "coverage", "light-late", "light-and-coverage")
# columns newer than the first tables, and the value an older table means by leaving them out
ADDED_COLUMNS = {"fitness_name": "light", "model": "paper", "engine": "kinematic"}
ENGINES = ("kinematic", "mujoco")  # the `engine` column: what moved the robots (docs/physics.md)
# after COLUMNS, a table has three columns per statistic its fitness reads (docs/tasks.md): NAME,
# NAME_g0, NAME_g1, the swarm's value and each group's (NaN for an empty group)
STATISTIC_COLUMN = re.compile(r"^[a-z][a-z0-9_]{0,63}$")


def episode_rows(
    cond, duration: float, seeds, result, fitness_name: str = "light", model: str = "paper", engine: str = "kinematic"
) -> list[dict]:
    """The rows of one condition's batch: every condition column, the seed, and the §6 metrics
    (`fitness` by the task's fitness function, named in `fitness_name`; `model` the model that ran,
    `engine` what moved the robots)."""
    rows = []
    for rep, seed in enumerate(seeds):
        rows.append(
            {
                "experiment": cond.experiment,
                "condition": cond.name,
                "arena": cond.arena,
                "n_robots": cond.n_robots,
                "counts": cond.counts_label,
                "r_dist": cond.r_dist,
                "controller": cond.controller,
                "regulator": cond.regulator,
                "period": cond.period,
                "duration": duration,
                "repetition": rep,
                "episode_seed": seed_label(seed),
                "fitness_name": fitness_name,
                "model": model,
                "engine": engine,
                "fitness": result.fitness[rep],
                "fitness_g0": result.group_fitness[rep, 0],
                "fitness_g1": result.group_fitness[rep, 1],
                "order": result.order[rep],
                "order_g0": result.group_order[rep, 0],
                "order_g1": result.group_order[rep, 1],
            }
        )
        for name, (swarm, groups) in getattr(result, "statistics", {}).items():
            rows[-1].update({name: swarm[rep], f"{name}_g0": groups[rep, 0], f"{name}_g1": groups[rep, 1]})
    return rows


def statistic_columns(rows: list[dict]) -> tuple[str, ...]:
    """The statistics' columns of `rows` (those after COLUMNS, in the first row's order)."""
    return tuple(c for c in rows[0] if c not in COLUMNS) if rows else ()


def _with_added_columns(lines: list[list[str]]) -> list[list[str]]:
    """The lines of a table written before some ADDED_COLUMNS existed, with those columns filled in."""
    if not lines or tuple(lines[0]) == COLUMNS:
        return lines
    for n in range(1, len(ADDED_COLUMNS) + 1):
        for missing in itertools.combinations(ADDED_COLUMNS, n):
            if tuple(lines[0]) == tuple(c for c in COLUMNS if c not in missing):
                out = [list(COLUMNS)]
                for cells in lines[1:]:
                    it = iter(cells)
                    out.append([ADDED_COLUMNS[c] if c in missing else next(it, "") for c in COLUMNS])
                return out
    return lines


def _cell(value) -> str:
    if isinstance(value, (float, np.floating)):
        return "nan" if math.isnan(value) else repr(float(value))  # repr: round-trips exactly
    return str(value)


def rows_text(rows: list[dict]) -> str:
    """The CSV text of `rows` with COLUMNS (what `write_rows` writes)."""
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    header = COLUMNS + statistic_columns(rows)
    writer.writerow(header)
    for row in rows:
        # a row made before a column was added means its default (ADDED_COLUMNS)
        writer.writerow([_cell(row[c] if c in row or c not in ADDED_COLUMNS else ADDED_COLUMNS[c]) for c in header])
    return buf.getvalue()


def write_rows(path, rows: list[dict]) -> None:
    """Write `rows` as a CSV with COLUMNS, atomically."""
    write_text(path, rows_text(rows))


def read_rows(path) -> list[dict]:
    """The rows of a tidy CSV (counts of robots and repetitions as int, metrics as float), or [] if there is no file.

    A damaged table (not UTF-8, truncated, a missing or non-numeric cell, a NaN or out-of-range
    fitness or order) is one UserError naming the file, the line and the column: nothing is averaged around.
    """
    path = Path(path)
    if not path.is_file():
        return []
    text = read_text(path)
    if text and not text.endswith("\n"):
        raise UserError(f"{str(path)!r} is truncated: its last line is incomplete")
    try:
        reader = csv.reader(io.StringIO(text, newline=""), strict=True)
        lines = list(reader)
    except csv.Error as exc:
        raise UserError(f"{str(path)!r} is damaged: {exc}") from None
    lines = _with_added_columns(lines)
    header = tuple(lines[0]) if lines else ()
    extra = header[len(COLUMNS) :]
    if (
        header[: len(COLUMNS)] != COLUMNS
        or not all(STATISTIC_COLUMN.match(c) for c in extra)
        or len(set(extra)) < len(extra)
    ):
        raise UserError(f"{str(path)!r} is not a hetswarm episode table (columns {list(header) or None})")
    rows = []
    for number, cells in enumerate(lines[1:], start=2):
        if len(cells) != len(header):
            raise UserError(
                f"{str(path)!r} line {number} has {len(cells)} cells, not {len(header)}: the table is damaged"
            )
        row = _parse_row(dict(zip(header, cells)), path, number)
        for c in extra:  # a statistic's value: a number, NaN for an empty group
            row[c] = _statistic_value(row[c], f"{str(path)!r} line {number}", c)
        rows.append(row)
    return rows


def _statistic_value(text: str, where: str, c: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise UserError(f"{where}: column {c!r} is {text!r}, not a number") from None
    if math.isinf(value):
        raise UserError(f"{where}: column {c!r} is infinite")
    return value


def _parse_row(row: dict, path: Path, number: int) -> dict:
    where = f"{str(path)!r} line {number}"
    for c in COLUMNS:
        if row[c] == "" and c != "regulator":  # the regulator of a fixed controller is empty
            raise UserError(f"{where}: column {c!r} is empty")
    if row["engine"] not in ENGINES:
        raise UserError(f"{where}: column 'engine' is {row['engine']!r}, not one of {', '.join(ENGINES)}")
    for c in INTEGER:
        try:
            row[c] = int(row[c])
        except ValueError:
            raise UserError(f"{where}: column {c!r} is {row[c]!r}, not an integer") from None
    for c in NUMERIC:
        try:
            value = float(row[c])
        except ValueError:
            raise UserError(f"{where}: column {c!r} is {row[c]!r}, not a number") from None
        if math.isnan(value) and c not in MAY_BE_NAN:
            raise UserError(f"{where}: column {c!r} is NaN, and it is always defined (§6)")
        if math.isinf(value):
            raise UserError(f"{where}: column {c!r} is infinite")
        bounded = c.startswith("order") or row["fitness_name"] in BOUNDED_FITNESS
        if bounded and (c in UNIT or c in GROUP_UNIT) and not math.isnan(value) and not 0.0 <= value <= 1.0:
            raise UserError(f"{where}: {c} {value!r} is outside [0, 1] (§6)")
        row[c] = value
    return row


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


def csv_table_text(header: list[str], body: list[list]) -> str:
    """A summary table as CSV text (what `write_csv_table` writes)."""
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(header)
    for row in body:
        writer.writerow([_cell(c) for c in row])
    return buf.getvalue()


def write_csv_table(path, header: list[str], body: list[list]) -> None:
    """A summary table as CSV, atomically."""
    write_text(path, csv_table_text(header, body))
