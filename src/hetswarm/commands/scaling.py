"""`hetswarm bench --scaling`: the cost per robot-control-period against N and threads, as a table,
scaling.json, scaling.csv and scaling.png (docs/performance.md)."""

from __future__ import annotations

import json
from pathlib import Path

import typer

from hetswarm import limits
from hetswarm.errors import UserError
from hetswarm.io import json_bytes, writable_dir, write_bytes

DEFAULT_OUT = Path("runs") / "bench-scaling"
FILES = ("scaling.json", "scaling.csv", "scaling.png")


def _ratio(point: dict) -> str:
    if point["relative_to_20"] is None:
        return "—"
    shown = f"{point['relative_to_20']:.2f}×"
    if point["target"] is not None:
        shown += f" (≤ {point['target']:g}× {'met' if point['meets_target'] else 'missed'})"
    return shown


def print_table(report: dict) -> None:
    from rich.console import Console
    from rich.table import Table

    table = Table(
        title=f"bench --scaling: {report['duration']:g} s episodes, median of {report['repeats']}, kernel only"
    )
    for col in ("N", "threads", "episodes", "kernel s", "Mrcp/s", "ns/rcp", "× N = 20", "spawn %"):
        table.add_column(col, justify="right")
    for p in report["points"]:
        table.add_row(
            f"{p['robots']:,}",
            str(p["threads"]),
            f"{p['episodes']:,}",
            f"{p['kernel_seconds']:.2f}",
            f"{p['rcp_per_second'] / 1e6:.2f}",
            f"{p['ns_per_rcp']:.1f}",
            _ratio(p),
            f"{100 * p['spawn_share']:.0f}",
        )
    console = Console()
    console.print(table)
    console.print(
        "Mrcp/s: million robot-control-periods per second of the kernel; ns/rcp: its cost per robot and "
        "control period; spawn %: initial_states' share of run_batch's time, outside the kernel's"
    )


def bench_scaling(
    sizes: str | None,
    threads_list: str | None,
    threads: int | None,
    min_seconds: float | None,
    duration: float | None,
    repeats: int,
    out: Path | None,
    as_json: bool,
) -> None:
    """Check every input, time the points, then write the three files (each atomic) and print."""
    from hetswarm.sim.bench import (
        MAX_MIN_SECONDS,
        SCALING_SIZES,
        check_threads,
        default_threads,
        run_scaling,
    )

    if threads_list is not None and threads is not None:
        raise UserError("give --threads-list or --threads, not both")
    size_values = limits.swarm_sizes(
        "--sizes", limits.int_list("--sizes", sizes) if sizes is not None else SCALING_SIZES
    )
    if threads_list is not None:
        thread_values = check_threads(limits.int_list("--threads-list", threads_list), "--threads-list")
    else:
        thread_values = check_threads(default_threads() if threads is None else (threads,), "--threads")
    min_seconds = limits.check_number(
        "--min-seconds",
        1.0 if min_seconds is None else min_seconds,
        0.0,
        MAX_MIN_SECONDS,
        low_open=True,
        why="seconds each point's timed batch runs at least",
    )
    if duration is not None:
        duration = limits.check_number("--duration", duration, 0.0, limits.MAX_DURATION, low_open=True, why="seconds")
        from hetswarm.model.task import Task

        Task(duration=duration)  # a multiple of the control period, or one line
    out = DEFAULT_OUT if out is None else Path(out)
    writable_dir(out)  # a bad folder fails now, not after minutes of timing; nothing is made yet
    for name in FILES:
        if (out / name).is_dir():
            raise UserError(f"cannot write {str(out / name)!r}: it is a directory")
    report = run_scaling(
        size_values,
        thread_values,
        min_seconds,
        duration,
        repeats,
        progress=lambda text: typer.echo(text, err=True),
    )
    from hetswarm.experiments.tidy import csv_table_text
    from hetswarm.report.scaling_figure import scaling_png
    from hetswarm.sim.bench import SCALING_COLUMNS, scaling_rows

    # all three built before the first is written: an interrupt leaves the old set or the new files whole
    contents = {
        "scaling.json": json_bytes(report),
        "scaling.csv": csv_table_text(list(SCALING_COLUMNS), scaling_rows(report)).encode("utf-8"),
        "scaling.png": scaling_png(report),
    }
    for name, data in contents.items():
        write_bytes(out / name, data)
    if as_json:
        typer.echo(json.dumps(report, indent=2))
        return
    print_table(report)
    typer.echo(f"written to {out}/: {', '.join(FILES)}")
