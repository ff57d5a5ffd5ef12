"""`hetswarm bench`: the kernel's and the reference's throughput on fixed workloads; with --scaling, the
cost per robot-control-period against N and threads, as a table, scaling.json, scaling.csv and
scaling.png (docs/performance.md)."""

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


def bench(
    repeats: int = typer.Option(3, help="Timed runs per workload (or per --scaling point); the median is reported."),
    reference_steps: int | None = typer.Option(
        None, help="Control periods of the one reference episode timed per workload (default 300)."
    ),
    threads: int | None = typer.Option(
        None, help="numba threads (default: all cores); with --scaling, time this count only."
    ),
    as_json: bool = typer.Option(False, "--json", help="Print JSON instead of a table."),
    scaling: bool = typer.Option(
        False, "--scaling", help="Time the cost per robot-control-period against N and threads (docs/performance.md)."
    ),
    sizes: str | None = typer.Option(None, help="--scaling: swarm sizes, e.g. 10,20,50 (default 10,20,…,2000)."),
    threads_list: str | None = typer.Option(
        None, "--threads-list", help="--scaling: thread counts, e.g. 1,2 (default 1, 2, 4, … up to the cores)."
    ),
    min_seconds: float | None = typer.Option(
        None, "--min-seconds", help="--scaling: each point's timed batch runs at least this long (default 1)."
    ),
    duration: float | None = typer.Option(
        None, help="--scaling: episode seconds of every point (default: chosen, 10 to 600 s)."
    ),
    out: Path | None = typer.Option(
        None, help="--scaling: folder of scaling.json, scaling.csv and scaling.png (default runs/bench-scaling)."
    ),
) -> None:
    """Throughput of the kernel and of the NumPy reference, in robot-control-periods per second; with
    --scaling, the kernel's cost per robot-control-period against the swarm size and the threads."""
    from hetswarm.sim.bench import check_threads, run_benchmarks

    limits.check_count("--repeats", repeats, 1, 1_000)
    scaling_only = {"--sizes": sizes, "--threads-list": threads_list, "--min-seconds": min_seconds}
    scaling_only |= {"--duration": duration, "--out": out}
    if scaling:
        if reference_steps is not None:
            raise UserError("--reference-steps times the fixed workloads; leave it out with --scaling")
        bench_scaling(sizes, threads_list, threads, min_seconds, duration, repeats, out, as_json)
        return
    given = [name for name, value in scaling_only.items() if value is not None]
    if given:
        raise UserError(f"{given[0]} is an option of --scaling; add --scaling or leave it out")
    reference_steps = 300 if reference_steps is None else reference_steps
    limits.check_count("--reference-steps", reference_steps, 1, 6_000, "the NumPy reference is slow: 600 s at most")
    if threads is not None:
        check_threads((threads,), "--threads")
    report = run_benchmarks(repeats=repeats, reference_steps=reference_steps, threads=threads)
    if as_json:
        typer.echo(json.dumps(report, indent=2))
        return
    from rich.console import Console
    from rich.table import Table

    table = Table(title=f"hetswarm bench: 600 s episodes, {report['threads']} numba threads, median of {repeats}")
    for col in ("workload", "kernel s", "kernel Mrcp/s", "reference Mrcp/s", "speed-up"):
        table.add_column(col, justify="right" if col != "workload" else "left")
    for row in report["workloads"]:
        table.add_row(
            row["name"],
            f"{row['kernel_seconds']:.2f}",
            f"{row['kernel_rate'] / 1e6:.2f}",
            f"{row['reference_rate'] / 1e6:.4f}",
            f"{row['speedup']:.0f}×",
        )
    console = Console()
    console.print(table)
    console.print(
        f"first kernel call (compile or cache load): {report['warmup_seconds']:.2f} s; "
        f"traced 600 s episode of 20 robots: {report['trace_megabytes']:.2f} MB in memory"
    )
    roof = report["roofline"]
    console.print(
        f"roofline (docs/performance.md): {roof['flops_per_rcp']['total']:.0f} flops and "
        f"{roof['bytes_per_rcp']:.0f} bytes per robot-control-period ({roof['neighbours_in_range']:.1f} "
        f"neighbours in range); {roof['achieved_gflops']:.2f} GFLOP/s of a measured "
        f"{roof['peak_gflops']['mul_add']:.1f} (multiply and add, the kernel's kind) and "
        f"{roof['peak_gflops']['fma']:.1f} (fused): {100 * roof['fraction_of_mul_add_peak']:.0f} % and "
        f"{100 * roof['fraction_of_fma_peak']:.0f} % of peak"
    )


def register(app: typer.Typer) -> None:
    app.command()(bench)
