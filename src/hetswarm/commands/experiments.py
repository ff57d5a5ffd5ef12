"""`hetswarm validate`, `report`, `reproduce` (SPEC §8, issue 4) and `check` (issue 8).

A validation is run in two steps: hetswarm.experiments.validate simulates and writes the results,
then `draw_validation` draws them (replay, video, figures) with hetswarm.report; this layer is the
one that may import both (issue 9).
"""

from __future__ import annotations

import time
from contextlib import contextmanager
from pathlib import Path

import typer

from hetswarm.commands.evolve import dask_timeout_option
from hetswarm.errors import UserError
from hetswarm.evolve.dask_watch import DEFAULT_TIMEOUT, check_timeout
from hetswarm.io import writable_dir

SCALES = ("smoke", "quick", "paper")
# §8.1: the re-test video at 20× real time, 15 frames per second (30 s of video for a 600 s episode)
VIDEO_FPS, VIDEO_SPEED, VIDEO_SIZE = 15, 20.0, 480


def draw_validation(out_dir, echo=print) -> Path:
    """Draw a validation directory's results: the re-test's replay and video (if not there yet), then
    every figure its data allows; each file is recorded in its checksums (issue 8). Returns `out_dir`."""
    from hetswarm import integrity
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
    with integrity.writing(out, folder="figures"):
        made = make_figures(out)
    for path in made:
        echo(f"figure {path}")
    echo(f"validation results in {out}")
    return out


def validate_and_draw(ctrl, out_dir, *, echo=print, **settings) -> Path:
    """What `hetswarm validate` writes: `run_validation(ctrl, out_dir, **settings)`, then `draw_validation`."""
    from hetswarm.experiments.validate import run_validation

    return draw_validation(run_validation(ctrl, out_dir, echo=echo, **settings), echo)


def select_controller(ctrl, runs_dir, target, *, select="training", reeval_reps=60, echo=print, **settings):
    """The controller `--select` picks in RUNS_DIR (`ctrl`, the training pick, or the best re-tested
    candidate), after both picks' re-tests are recorded in TARGET/selection (SPEC §9 seeds, id 9).

    The validation's settings are checked first, so that no re-test is written into a validation
    directory of other settings; `settings` are the validation's reps, seed, duration, regulator.
    """
    from hetswarm.experiments import selection
    from hetswarm.experiments.validate import check_resumable, check_settings

    selection.check_select(select)
    training, label, reg = check_settings(ctrl.task, target, **settings)
    check_resumable(
        target, training, settings.get("reps", 60), settings.get("seed", 0), label, reg, settings.get("sizes")
    )
    start = time.perf_counter()
    sel = selection.reevaluate(
        runs_dir, target, reps=reeval_reps, seed=settings.get("seed", 0), duration=settings.get("duration"), echo=echo
    )
    picked = sel.picked(select)
    selection.check_pick(target, picked, select)
    echo(f"selection done in {time.perf_counter() - start:.1f} s; validating the {select} pick")
    return picked


def validate(
    runs_dir: Path = typer.Argument(
        ..., help="A run directory written by `hetswarm evolve` (its best controller is validated)."
    ),
    controller: Path | None = typer.Option(
        None, help="Validate this controller file (.json, a SavedController) instead."
    ),
    reps: int = typer.Option(60, help="Episodes per condition (SPEC §8: 60)."),
    seed: int = typer.Option(
        0, help="Experiment seed: episode seeds are (seed, experiment, configuration, repetition)."
    ),
    only: str | None = typer.Option(
        None,
        help="Comma-separated experiments: retest, ratios, regulator, adaptive, "
        "periods, scalability, robustness, aggregate (default: all).",
    ),
    out: Path | None = typer.Option(None, "--out", "-o", help="Output directory (default RUNS_DIR/validation)."),
    duration: float | None = typer.Option(None, help="Episode length in seconds (default: the training task's)."),
    regulator: str | None = typer.Option(
        None,
        help="Regulator of the adaptive controller: derived (from the ratio results; the default), "
        "paper, released (the default under the released regulator aspect), or a regulator .toml file.",
    ),
    model: str | None = typer.Option(
        None,
        help="Model to validate under (docs/fidelity.md): default the one the controller was evolved under; "
        "any aspect but the network may change.",
    ),
    quiet: bool = typer.Option(False, "--quiet", "-q", help="Only the last line."),
    select: str = typer.Option(
        "training",
        help="Which controller: training (the highest training fitness, as the paper) or reeval (the best "
        "mean of the runs' top candidates re-tested on --reeval-reps episodes); both are re-tested.",
    ),
    reeval_reps: int = typer.Option(60, help="Re-test episodes per candidate for --select (the same for all)."),
    sizes: str | None = typer.Option(
        None,
        help="Comma-separated swarm sizes of the scalability experiment (§8.5), run in ascending order "
        "(default: the paper's 10,20,50); the spawn box grows with √N (§2).",
    ),
    elite: str | None = typer.Option(
        None,
        help="Validate an elite of a map-elites run's final archive: its cell, one bin index per descriptor "
        "(e.g. 3,7,2), or best; from the run whose elite there is best unless --run is given.",
    ),
    run: int | None = typer.Option(None, help="With --elite: the run whose archive the elite is taken from."),
) -> None:
    """Run the validation experiments of SPEC §8 on the best controller; resumes an interrupted run."""
    from hetswarm import limits
    from hetswarm.experiments.registry import parse_only, parse_sizes
    from hetswarm.experiments.selection import check_select
    from hetswarm.experiments.validate import load_controller

    parse_only(only)
    swarm_sizes = parse_sizes(sizes)
    check_select(select)
    limits.check_count("--reeval-reps", reeval_reps, 1, limits.MAX_REPS, "re-test episodes per candidate")
    if controller is not None and select == "reeval":
        raise UserError(
            "--select reeval re-tests a run directory's best candidates, and --controller FILE has none "
            "to re-evaluate: drop one of the two options"
        )
    check_elite_options(elite, run, controller, select)
    if model is not None:
        from hetswarm.model.fidelity import Model

        Model.parse(model)  # a bad name fails before the run directory is read
    target = out if out is not None else Path(runs_dir) / "validation"
    settings = {
        "reps": reps,
        "seed": seed,
        "duration": duration,
        "regulator": regulator,
        "model": model,
        "sizes": swarm_sizes,
    }
    with reading_run(runs_dir, "validate", target):
        if elite is not None:
            from hetswarm.evolve.archive import elite_controller

            ctrl, cell = elite_controller(runs_dir, elite, run)
            (typer.echo if not quiet else (lambda _: None))(
                f"elite of cell {','.join(map(str, cell))}: run {ctrl.run} generation {ctrl.generation} "
                f"candidate {ctrl.candidate}, training fitness {ctrl.fitness:.4f}"
            )
        else:
            ctrl = load_controller(runs_dir, controller)
        start = time.perf_counter()
        echo = (lambda _: None) if quiet else typer.echo
        picked = controller is None and elite is None  # the run directory's pick, by --select
        with writing_validation(ctrl, target, "validate", settings):
            if picked:
                ctrl = select_controller(
                    ctrl, runs_dir, target, select=select, reeval_reps=reeval_reps, echo=echo, **settings
                )
            validate_and_draw(
                ctrl, target, only=only, echo=echo, select=select if picked else None, elite=elite, **settings
            )
    typer.echo(f"validation done in {time.perf_counter() - start:.1f} s: {target}")


@contextmanager
def reading_run(runs_dir, stage: str, target=None):
    """A reader's (shared) lock on RUNS_DIR while a validation reads it, if it is a run directory: refused
    while `evolve` writes it (docs/reliability.md, "Two writers, one directory"). Not when the validation
    is written into RUNS_DIR itself (`--out RUNS_DIR`): its writer's lock is the same file, and covers both."""
    from hetswarm import locks
    from hetswarm.evolve import rundir

    runs_dir = Path(runs_dir)
    into_itself = target is not None and Path(target).resolve() == runs_dir.resolve()
    if into_itself or not (runs_dir / rundir.CONFIG).is_file():  # (--controller FILE with a folder that is no run)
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
    from hetswarm.experiments.validate import check_settings
    from hetswarm.io import ensure_dir

    check_settings(ctrl.task, target, **settings)
    ensure_dir(target)
    with locks.holding(target, stage, hint="wait for it to finish, or use another --out"):
        yield


def check_elite_options(elite: str | None, run: int | None, controller, select: str) -> None:
    """`--elite` picks the controller itself: not with --controller or --select reeval; --run only with it."""
    if elite is None:
        if run is not None:
            raise UserError("--run chooses the archive of --elite: give --elite CELL too, or drop --run")
        return
    if controller is not None:
        raise UserError(
            "--elite picks an elite of the run directory's archive and --controller FILE gives another "
            "controller: drop one of the two options"
        )
    if select == "reeval":
        raise UserError(
            "--elite picks the elite of an archive cell and --select reeval the best re-tested candidate: "
            "drop one of the two options"
        )


def report(
    runs_dir: Path = typer.Argument(..., help="A run directory with a validation (see `hetswarm validate`)."),
    validation: Path | None = typer.Option(
        None, help="Validation directory inside RUNS_DIR (default RUNS_DIR/validation)."
    ),
) -> None:
    """Write RUNS_DIR/report.md and a self-contained RUNS_DIR/report.html."""
    from hetswarm.report.report import write_report

    md, page = write_report(runs_dir, validation)
    typer.echo(f"report: {page} (and {md})")


def reproduce(
    scale: str = typer.Option("quick", help="smoke (≤ 1 min), quick (≈ 5 min) or paper (SPEC's values everywhere)."),
    out: Path | None = typer.Option(None, "--out", "-o", help="Run directory (default runs/reproduce-<scale>)."),
    seed: int = typer.Option(0, help="Validation seed."),
    evolution_seed: int | None = typer.Option(
        None, help="Evolution seed (default: the scale's, e.g. 2024); `replicate` runs several (docs/replication.md)."
    ),
    model: str = typer.Option("paper", help="Model: paper, released, or paper+ASPECT+… (docs/fidelity.md)."),
    quiet: bool = typer.Option(False, "--quiet", "-q", help="Fewer progress lines."),
    select: str = typer.Option("training", help="Which controller is validated: training or reeval (see validate)."),
    reeval_reps: int | None = typer.Option(
        None, help="Re-test episodes per candidate for --select (default: the scale's; smoke 3, else 60)."
    ),
    sizes: str | None = typer.Option(
        None, help="Swarm sizes of the scalability experiment, e.g. 10,20,50,200 (see validate; default 10,20,50)."
    ),
    dask: str | None = typer.Option(None, help="Evaluate the evolution on Dask: a scheduler address or local:N."),
    dask_timeout: float = dask_timeout_option(),
) -> None:
    """Evolve, validate and report in one go: the paper's whole pipeline at the chosen scale."""
    from hetswarm.config import load_config
    from hetswarm.experiments.registry import parse_sizes

    _check_scale(scale)
    check_dask(dask, dask_timeout)
    swarm_sizes = parse_sizes(sizes)
    target = out if out is not None else Path("runs") / f"reproduce-{scale}"
    writable_dir(target)  # created with its parents when the first file is written
    overrides = {"model.name": model} | ({"seed": evolution_seed} if evolution_seed is not None else {})
    config = load_config(scale, overrides)  # the evolution seed is the config's (SPEC §9), validated there
    reeval_reps = _check_pipeline(config, target, scale, seed, select, reeval_reps, sizes=swarm_sizes)
    start = time.perf_counter()
    _pipeline(
        config,
        target,
        scale,
        seed,
        select,
        reeval_reps,
        quiet=quiet,
        sizes=swarm_sizes,
        dask=dask,
        dask_timeout=dask_timeout,
    )
    typer.echo(f"done in {time.perf_counter() - start:.0f} s; report: {target / 'report.html'}")


def _check_scale(scale: str) -> None:
    if scale not in SCALES:
        raise UserError(f"unknown scale {scale!r}; valid: {', '.join(SCALES)}")


def check_dask(dask: str | None, dask_timeout: float) -> None:
    """--dask and --dask-timeout checked before any stage writes (the scheduler is reached by the evolution)."""
    from hetswarm.evolve.evaluate import parse_dask

    check_timeout(dask_timeout)
    if dask is not None:
        parse_dask(dask)


def _check_pipeline(
    config, target: Path, scale: str, seed: int, select: str, reeval_reps: int | None, sizes=None
) -> int:
    """Every setting of every stage of `reproduce` checked before the evolution stage writes anything
    (issue 8); returns the re-test episodes per candidate of the selection."""
    from hetswarm.evolve.rundir import check_out_dir
    from hetswarm.experiments import selection
    from hetswarm.experiments.scales import validation_scale
    from hetswarm.experiments.validate import check_resumable, check_settings

    selection.check_select(select)
    vscale = validation_scale(scale)
    training, label, reg = check_settings(
        config.to_task(), target / "validation", reps=vscale.reps, seed=seed, duration=vscale.duration, sizes=sizes
    )
    check_out_dir(target, config)
    check_resumable(target / "validation", training, vscale.reps, seed, label, reg, sizes)
    reeval_reps = vscale.reeval_reps if reeval_reps is None else reeval_reps
    selection.check_settings(
        config.to_task(), target / "validation", reps=reeval_reps, seed=seed, duration=vscale.duration
    )
    return reeval_reps


def _pipeline(
    config,
    target: Path,
    scale,
    seed,
    select,
    reeval_reps,
    *,
    quiet=False,
    dask=None,
    dask_timeout=DEFAULT_TIMEOUT,
    prefix="",
    sizes=None,
) -> None:
    """`reproduce`'s stages on a checked config: evolve, select and validate, report (each resumes)."""
    from hetswarm.evolve import finished_best, run_experiment
    from hetswarm.experiments.scales import validation_scale
    from hetswarm.report.report import write_report

    vscale = validation_scale(scale)
    start = time.perf_counter()
    echo = (lambda _: None) if quiet else typer.echo
    typer.echo(
        f"{prefix}[1/3] evolution ({scale}: {config.runs} run(s) × {config.optimiser.generations} generations, "
        f"model {config.to_task().model}) → {target}"
    )
    run_experiment(config, target, dask=dask, quiet=quiet, dask_timeout=dask_timeout)
    t_evolve = time.perf_counter() - start
    typer.echo(f"{prefix}[2/3] validation ({vscale.reps} repetitions per condition) after {t_evolve:.0f} s")
    settings = {"reps": vscale.reps, "seed": seed, "duration": vscale.duration, "sizes": sizes}
    with reading_run(target, "validate"):
        best = finished_best(target)
        with writing_validation(best, target / "validation", "validate", settings):
            picked = select_controller(
                best, target, target / "validation", select=select, reeval_reps=reeval_reps, echo=echo, **settings
            )
            validate_and_draw(picked, target / "validation", echo=echo, select=select, **settings)
    t_validate = time.perf_counter() - start - t_evolve
    typer.echo(
        f"{prefix}[3/3] report after {time.perf_counter() - start:.0f} s "
        f"(evolution {t_evolve:.0f} s, validation {t_validate:.0f} s)"
    )
    write_report(target)


def ablate(
    scale: str = typer.Option(
        "quick", help="smoke (≈ 1 min), quick (≈ 17 min on 2 cores) or paper (a cluster's work: --dask)."
    ),
    aspects: str | None = typer.Option(
        None, help="Comma-separated aspects to switch one at a time (default all six: network, wheels, …)."
    ),
    out: Path | None = typer.Option(None, "--out", "-o", help="Ablation directory (default runs/ablate-<scale>)."),
    seed: int = typer.Option(
        0, help="Validation seed (the evolution seeds are the scale's, the same for every variant)."
    ),
    select: str = typer.Option("training", help="Which controller each variant validates: training or reeval."),
    reeval_reps: int | None = typer.Option(
        None, help="Re-test episodes per candidate (default: the scale's; smoke 3, else 60)."
    ),
    dask: str | None = typer.Option(None, help="Evaluate the evolutions on Dask: a scheduler address or local:N."),
    dask_timeout: float = dask_timeout_option(),
    quiet: bool = typer.Option(False, "--quiet", "-q", help="Fewer progress lines."),
    seeds: str | None = typer.Option(
        None,
        help="Run every variant over several evolution seeds (a count, or a list such as 1,2,7; see `replicate`): "
        "the table then shows per variant 'holds in k of n' and the pooled effects (docs/replication.md).",
    ),
) -> None:
    """Which difference from the authors' released code moves which finding (docs/fidelity.md).

    For the paper's model, each aspect alone switched to the released code's, and all of them
    together, it evolves (same seeds), validates and reports one run directory per variant, then
    writes OUT/ablation.md and OUT/ablation.html; run again on the same --out to resume.
    """
    from hetswarm.config import load_config
    from hetswarm.experiments.ablation import parse_aspects, variant_dir, variants

    _check_scale(scale)
    check_dask(dask, dask_timeout)
    names = variants(parse_aspects(aspects))
    target = out if out is not None else Path("runs") / f"ablate-{scale}"
    writable_dir(target)
    if seeds is not None:
        from hetswarm.commands.replicate import ablate_seeds

        return ablate_seeds(
            target, names, scale, seeds, seed, select, reeval_reps, quiet=quiet, dask=dask, dask_timeout=dask_timeout
        )
    configs = {m: load_config(scale, {"model.name": m}) for m in names}
    reeval = {m: _check_pipeline(configs[m], variant_dir(target, m), scale, seed, select, reeval_reps) for m in names}
    start = time.perf_counter()
    for i, m in enumerate(names):
        typer.echo(f"== variant {i + 1}/{len(names)}: model {m}")
        _pipeline(
            configs[m],
            variant_dir(target, m),
            scale,
            seed,
            select,
            reeval[m],
            quiet=quiet,
            dask=dask,
            dask_timeout=dask_timeout,
            prefix="  ",
        )
    table = write_ablation(target, names, {"scale": scale, "seed": seed, "select": select})
    typer.echo(f"done in {time.perf_counter() - start:.0f} s; ablation: {table}")


def write_ablation(target: Path, names: list[str], settings: dict) -> Path:
    """OUT/ablation.json, .md and .html from the variants' validations, then each variant's report
    again, now with a "holds under" line per finding. Returns the HTML page."""
    from hetswarm.experiments.ablation import variant_dir, variant_row
    from hetswarm.report.ablation import write_ablation_report
    from hetswarm.report.report import write_report

    rows = [variant_row(target, m) for m in names]
    page = write_ablation_report(target, rows, settings)
    for m in names:
        write_report(variant_dir(target, m))
    return page


def _scopes(directory: Path) -> list:
    """(folder, files) for every checksum list a directory has or should have: the run directory's
    root, each run, each validation inside (or the validation directory itself); `files()` lists
    the files hetswarm writes there (what --accept records)."""
    from hetswarm import integrity, locks
    from hetswarm.evolve import rundir
    from hetswarm.experiments.ablation import TABLE as ABLATION_TABLE
    from hetswarm.experiments.replication import SETTINGS as REPLICATION_SETTINGS
    from hetswarm.experiments.validate import MANIFEST
    from hetswarm.report.ablation import FILES as ABLATION_FILES
    from hetswarm.report.replication import FIGURE
    from hetswarm.report.replication import FILES as REPLICATION_FILES

    REPLICATION_FIGURES = (f"{FIGURE}.png", f"{FIGURE}.pdf")

    if not directory.is_dir():
        raise UserError(f"{str(directory)!r} is not a directory")

    def named(root: Path, names):
        return lambda: [n for n in names if (root / n).is_file()]

    def everything(root: Path):
        return lambda: sorted(
            p.relative_to(root).as_posix()
            for p in root.rglob("*")
            if p.is_file()
            and p.name not in (integrity.FILE, locks.LOCK)  # the lock's note changes with every writer
            and not (p.name.startswith(".") and p.name.endswith(".tmp"))
        )

    found = []
    if (directory / REPLICATION_SETTINGS).is_file():  # a replication: its own files, then each seed's run directory
        found.append((directory, named(directory, (REPLICATION_SETTINGS, *REPLICATION_FILES, *REPLICATION_FIGURES))))
        for child in sorted(directory.glob("seed-*")):
            if child.is_dir():
                found += _scopes(child)
        return found
    if (directory / ABLATION_TABLE).is_file():  # an ablation: its own files, then each variant's run directory
        found.append((directory, named(directory, ABLATION_FILES)))
        for child in sorted(directory.iterdir()):
            if child.is_dir() and ((child / rundir.CONFIG).exists() or (child / integrity.FILE).exists()):
                found += _scopes(child)
        return found
    if (directory / MANIFEST).is_file():
        found.append((directory, everything(directory)))
    elif (
        (directory / rundir.CONFIG).exists()
        or (directory / rundir.RUNS).is_dir()
        or (directory / integrity.FILE).exists()
    ):
        found.append((directory, named(directory, rundir.ROOT_FILES)))
        for run in sorted((directory / rundir.RUNS).glob("run_*")):
            if run.is_dir():
                found.append((run, named(run, rundir.RUN_FILES)))
        for child in sorted(directory.iterdir()):
            if child.is_dir() and (child / MANIFEST).is_file():
                found.append((child, everything(child)))
    if not found:
        raise UserError(
            f"{str(directory)!r} is not a hetswarm run or validation directory "
            f"(it has no {rundir.CONFIG}, {rundir.RUNS}/ or {MANIFEST})"
        )
    known = {root.resolve() for root, _ in found}
    for extra in sorted(directory.rglob(integrity.FILE)):  # any other checksum list (e.g. a --out inside)
        if extra.parent.resolve() not in known:
            found.append((extra.parent, lambda root=extra.parent: integrity.listed(root)))
    return found


def check(
    directory: Path = typer.Argument(
        ..., help="A run directory (its runs and validations are checked too) or a validation directory."
    ),
    accept: bool = typer.Option(
        False,
        "--accept",
        help="Record the files as they are now (e.g. a directory made by an "
        "older hetswarm): you vouch that they are as hetswarm wrote them.",
    ),
) -> None:
    """Verify every file hetswarm wrote in DIR against its checksums; one line per problem, exit 2 if any."""
    from hetswarm import integrity

    found = _scopes(Path(directory))
    if accept:
        for root, files in found:
            n = integrity.accept(root, files())
            typer.echo(f"recorded {n} file{'s' if n != 1 else ''} of {root} as they are now")
        return
    problems, listed = [], 0
    for line in machine_lines(found, problems):
        typer.echo(line)
    for root, files in found:
        if not (root / integrity.FILE).exists():
            present = files()
            if present:
                problems.append(f"{str(root)!r} has no {integrity.FILE}: its {len(present)} file(s) cannot be verified")
            continue
        problems += integrity.verify(root)
        try:
            listed += len(integrity.listed(root))
        except UserError:
            pass
    for line in problems:
        typer.echo(line)
    if problems:
        raise UserError(
            f"{len(problems)} problem{'s' if len(problems) != 1 else ''} in {str(directory)!r}; restore the "
            f"files named above, or if they are as they should be, `hetswarm check {directory} --accept` "
            "records them as they are now"
        )
    typer.echo(
        f"{directory}: intact ({listed} file{'s' if listed != 1 else ''} in {len(found)} checksum list"
        f"{'s' if len(found) != 1 else ''})"
    )


def machine_lines(found, problems: list[str]) -> list[str]:
    """What each run and validation directory among `found` records of where it was made, and one line
    per difference from this process's machine (hetswarm.machine); a damaged record joins `problems`."""
    from hetswarm import machine
    from hetswarm.evolve import rundir
    from hetswarm.experiments.validate import MANIFEST

    lines = []
    for root, _ in found:
        if not any((root / name).is_file() for name in (rundir.CONFIG, MANIFEST, machine.FILE)):
            continue  # a run folder, or a replication's or ablation's own files: not where a machine is recorded
        try:
            lines += [f"{str(root)!r} {line}" for line in machine.report_lines(root)]
        except UserError as exc:
            problems.append(str(exc))
    return lines


def register(app: typer.Typer) -> None:
    app.command()(validate)
    app.command()(report)
    app.command()(reproduce)
    app.command()(ablate)
    app.command()(check)
