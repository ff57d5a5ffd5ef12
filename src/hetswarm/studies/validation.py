"""A validation's stages after the simulation: the `--select` pick before it, the drawings after it.

A validation runs in two steps: hetswarm.experiments.validate simulates and writes the results,
then `draw_validation` draws them (replay, video, figures) with hetswarm.report; this layer is the
lowest that may import both (docs/extending.md, "Layers").
"""

from __future__ import annotations

import time
from contextlib import contextmanager
from pathlib import Path

# §8.1: the re-test video at 20× real time, 15 frames per second (30 s of video for a 600 s episode)
VIDEO_FPS, VIDEO_SPEED, VIDEO_SIZE = 15, 20.0, 480


@contextmanager
def reading_run(runs_dir, stage: str, target=None):
    """A reader's (shared) lock on RUNS_DIR while a validation reads it, if it is a run directory: refused
    while `evolve` writes it (docs/reliability.md, "Two writers, one directory"). Not when the validation
    is written into RUNS_DIR itself (`--out RUNS_DIR`): its writer's lock is the same file, and covers both."""
    from hetswarm import locks
    from hetswarm.evolve.directory import CONFIG

    runs_dir = Path(runs_dir)
    into_itself = target is not None and Path(target).resolve() == runs_dir.resolve()
    if into_itself or not (runs_dir / CONFIG).is_file():  # (--controller FILE with a folder that is no run)
        yield
        return
    with locks.holding(runs_dir, stage, shared=True, hint=f"wait for it to finish, then {stage} again"):
        yield


@contextmanager
def writing_validation(ctrl, target: Path, stage: str, settings: dict):
    """The writer's (exclusive) lock on the validation directory TARGET, taken once the settings are
    known to be valid (a refused command creates nothing): a second `validate`, or a `report`, is
    refused naming this process."""
    from hetswarm import locks
    from hetswarm.experiments.validation_settings import check_settings
    from hetswarm.io import ensure_dir

    check_settings(ctrl.task, target, **settings)
    ensure_dir(target)
    with locks.holding(target, stage, hint="wait for it to finish, or use another --out"):
        yield


def draw_validation(out_dir, echo=print) -> Path:
    """Draw a validation directory's results: the re-test's replay and video (if not there yet), then
    every figure its data allows; each file is recorded in its checksums (docs/reliability.md). Returns `out_dir`."""
    from hetswarm import integrity
    from hetswarm.experiments.validation_dir import ValidationDirectory
    from hetswarm.report.validation_figures import make_figures
    from hetswarm.report.video import write_video
    from hetswarm.report.viewer import write_replay
    from hetswarm.sim.batch import load_trace

    out = Path(out_dir)
    trace_path, replay, video = (
        out / "retest" / "trace.npz",
        out / "retest" / "replay.html",
        out / "retest" / "retest.mp4",
    )
    if trace_path.is_file() and not (replay.is_file() and video.is_file()):
        trace = load_trace(trace_path)
        if not replay.is_file():
            with integrity.writing(out, ["retest/replay.html"]):
                write_replay(trace, replay)
            echo(f"replay {replay}")
        if not video.is_file():
            with integrity.writing(out, ["retest/retest.mp4"]):
                write_video(trace, video, fps=VIDEO_FPS, speed=VIDEO_SPEED, size=VIDEO_SIZE, progress=False)
            echo(f"video {video}")
    val = ValidationDirectory.open(out)  # verified once, the replay's and video's checksums included
    with integrity.writing(out, folder="figures"):
        made = make_figures(val)
    for path in made:
        echo(f"figure {path}")
    echo(f"validation results in {out}")
    return out


def validate_and_draw(ctrl, out_dir, *, echo=print, **settings) -> Path:
    """What `hetswarm validate` writes: `run_validation(ctrl, out_dir, **settings)`, then `draw_validation`."""
    from hetswarm.experiments.validate import run_validation

    return draw_validation(run_validation(ctrl, out_dir, echo=echo, **settings), echo)


def select_controller(runs, target, *, select="training", reeval_reps=60, echo=print, **settings):
    """The controller `--select` picks in the opened run directory `runs` (its best, the training pick,
    or the best re-tested candidate), after both picks' re-tests are recorded in TARGET/selection
    (SPEC §9 seeds, id 9).

    The validation's settings are checked first, so that no re-test is written into a validation
    directory of other settings; `settings` are the validation's reps, seed, duration, regulator.
    """
    from hetswarm.experiments import selection
    from hetswarm.experiments.validation_settings import check_resumable, check_settings

    selection.check_select(select)
    training, label, reg = check_settings(runs.best.task, target, **settings)
    check_resumable(
        target, training, settings.get("reps", 60), settings.get("seed", 0), label, reg, settings.get("sizes")
    )
    start = time.perf_counter()
    sel = selection.reevaluate(
        runs, target, reps=reeval_reps, seed=settings.get("seed", 0), duration=settings.get("duration"), echo=echo
    )
    picked = sel.picked(select)
    selection.check_pick(target, picked, select)
    echo(f"selection done in {time.perf_counter() - start:.1f} s; validating the {select} pick")
    return picked
