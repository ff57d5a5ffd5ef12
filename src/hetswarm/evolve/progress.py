"""Progress of an evolution: a rich bar per run on a terminal, plain log lines otherwise."""

from __future__ import annotations

import sys
import threading

from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn


class EvolutionProgress:
    """Bars on stderr when it is a terminal; otherwise a log line every ~10 % of a run.

    `quiet` drops bars and log lines; the one-line summary per finished run (stdout) stays.
    """

    def __init__(self, quiet: bool = False):
        self.quiet = quiet
        self.err = Console(stderr=True)
        self.live = not quiet and self.err.is_terminal
        self.bars = None
        self.tasks: dict[int, int] = {}
        self.lock = threading.Lock()

    def __enter__(self) -> EvolutionProgress:
        if self.live:
            self.bars = Progress(
                TextColumn("run {task.fields[run]:>3}"),
                BarColumn(bar_width=20),
                MofNCompleteColumn(),
                TextColumn("best {task.fields[best]}  mean {task.fields[mean]}  {task.fields[eps]} ep/s"),
                TimeElapsedColumn(),
                TextColumn("ETA"),
                TimeRemainingColumn(),
                console=self.err,
                transient=False,
            )
            self.bars.__enter__()
        return self

    def __exit__(self, *exc) -> None:
        if self.bars is not None:
            self.bars.__exit__(*exc)

    def note(self, line: str) -> None:
        """A log line on stderr (not with --quiet)."""
        if not self.quiet:
            (
                self.bars.console.print(line, highlight=False)
                if self.bars is not None
                else print(line, file=sys.stderr, flush=True)
            )

    def warn(self, line: str) -> None:
        """A line on stderr also with --quiet: something to act on (e.g. no Dask worker connected)."""
        if self.bars is not None:
            self.bars.console.print(line, highlight=False, markup=False)
        else:
            print(line, file=sys.stderr, flush=True)

    def start(self, run: int, done: int, total: int) -> None:
        if 0 < done < total:
            self.note(f"run {run}: resuming after generation {done} of {total}")
        if self.bars is not None:
            with self.lock:
                self.tasks[run] = self.bars.add_task(
                    "", total=total, completed=done, run=run, best="—", mean="—", eps="—"
                )

    def generation(self, run: int, done: int, total: int, best: float, mean: float, eps: float) -> None:
        """After each generation: `done` of `total`, the generation's best and mean median fitness."""
        if self.bars is not None:
            self.bars.update(self.tasks[run], completed=done, best=f"{best:.4f}", mean=f"{mean:.4f}", eps=f"{eps:,.0f}")
        elif not self.quiet and (done == total or done % max(1, total // 10) == 0):
            print(
                f"run {run}: generation {done}/{total}  best {best:.4f}  mean {mean:.4f}  {eps:,.0f} episodes/s",
                file=sys.stderr,
                flush=True,
            )

    def summary(self, line: str) -> None:
        """One line per finished run, on stdout (also with --quiet)."""
        print(line, flush=True)  # while bars are live, rich redirects stdout above them
