"""`report.md` and a self-contained `report.html` of a run directory: evolution + validation (SPEC §7, §8, §10).

The report is written from a ValidatedRun (hetswarm.experiments.validation_dir): the run directory
and its validation, each verified against its checksums once when opened (docs/reliability.md), each
part read once; a file that is damaged anyway (e.g. accepted with `hetswarm check --accept`) is one
UserError line naming it, never a number averaged around it.
"""

from __future__ import annotations

import contextlib
import csv
import datetime as _dt
from pathlib import Path

import numpy as np

from hetswarm import integrity, locks
from hetswarm.errors import UserError
from hetswarm.experiments.findings import findings, task_of
from hetswarm.experiments.tidy import markdown_table
from hetswarm.experiments.validation_dir import ValidatedRun, ValidationDirectory
from hetswarm.io import read_text, write_text
from hetswarm.report.page import TITLE, markdown_to_html

PROGRESS_COLUMNS = ("generation", "best", "mean", "sd", "best_so_far")


def read_progress(path: Path) -> list[dict[str, float]]:
    """progress.csv as numbers; a truncated, binary or non-numeric table is one UserError line."""
    text = read_text(path)
    if text and not text.endswith("\n"):
        raise UserError(f"{str(path)!r} is truncated: its last line is incomplete")
    try:
        lines = list(csv.reader(text.splitlines(), strict=True))
    except csv.Error as exc:
        raise UserError(f"{str(path)!r} is damaged: {exc}") from None
    if not lines or tuple(lines[0][: len(PROGRESS_COLUMNS)]) != PROGRESS_COLUMNS:
        raise UserError(f"{str(path)!r} is not a hetswarm progress table (columns {lines[0] if lines else None})")
    rows = []
    for number, cells in enumerate(lines[1:], start=2):
        if len(cells) != len(lines[0]):
            raise UserError(
                f"{str(path)!r} line {number} has {len(cells)} cells, not {len(lines[0])}: the table is damaged"
            )
        try:
            row = {k: float(v) for k, v in zip(lines[0], cells)}
        except ValueError:
            raise UserError(f"{str(path)!r} line {number} holds a value that is not a number") from None
        if (
            not all(np.isfinite(list(row.values())))
            or not 0.0 <= row["best"] <= 1.0
            or not 0.0 <= row["best_so_far"] <= 1.0
        ):
            raise UserError(f"{str(path)!r} line {number} holds a NaN, infinite or out-of-range fitness")
        rows.append(row)
    return rows


def evolution_numbers(runs) -> dict | None:
    """Per run, from progress.csv: best of generation 0, final best-so-far, and when 90 % of it was reached."""
    from hetswarm.evolve.run_folder import PROGRESS

    out = {}
    for run in runs.runs if runs is not None else ():
        path = run.path / PROGRESS
        rows = read_progress(path) if path.is_file() else []
        if not rows:
            continue
        best = np.array([float(r["best_so_far"]) for r in rows])
        first = float(rows[0]["best"])
        reach = int(np.argmax(best >= first + 0.9 * (best[-1] - first))) if best[-1] > first else 0
        out[run.path.name] = {"first": first, "final": float(best[-1]), "generations": len(rows), "reach90": reach}
    return out or None


def evolution_figure(runs, stem: Path) -> list[Path]:
    """Figure 5 (hetswarm.report.evolution_figure), when the run directory has runs (else nothing)."""
    from hetswarm.evolve.run_folder import RUNS
    from hetswarm.report.evolution_figure import plot_evolution

    if runs is None or not (runs.path / RUNS).is_dir():
        return []
    return [p for p in plot_evolution(runs, stem) if p.is_file()]


def archive_figure(runs, stem: Path) -> list[Path]:
    """The quality-diversity archive as a heat-map (hetswarm plot archive), for a kind that keeps one."""
    from hetswarm.report.archive_figure import plot_archive

    if runs is None or not (runs.keeps_archive and runs.archived_runs):
        return []
    return [Path(p) for p in plot_archive(runs, stem)]


def _img(path: Path, base: Path, caption: str) -> str:
    return f"![{caption}]({path.relative_to(base).as_posix()})\n\n*{caption}*\n\n"


def _section(title: str, body: str) -> str:
    return f"## {title}\n\n{body.strip()}\n\n"


def build_markdown(study: ValidatedRun) -> str:
    """The report as Markdown; images are paths relative to the run directory (`study.root`)."""
    runs_dir, val = study.root, study.validation
    parts = [
        f"# {TITLE}\n\n",
        f"Run directory `{runs_dir}`, validation `{val.path}`; generated {_dt.datetime.now(_dt.UTC):%Y-%m-%d %H:%M} UTC "
        "by hetswarm. Numbers in brackets, or in the *paper* columns, are the paper's (SPEC §10). Physics differ "
        "on purpose (SPEC §11: kinematic model instead of Isaac Gym), so numbers compare in kind, not exactly"
        + (
            "; the section *Transfer to rigid-body physics* re-tests the controller in MuJoCo.\n\n"
            if val.summary_markdown("transfer") is not None
            else " (`hetswarm validate RUNS_DIR --only transfer` re-tests them in MuJoCo, docs/physics.md).\n\n"
        ),
    ]
    task = task_of(val)
    if task != "light":
        parts.append(
            f"The task is `{task}` (docs/tasks.md), not the paper's light: each finding asks the paper's question "
            "of this task, and the paper's numbers are the light task's, shown for its question only; the "
            "re-test's comparison with the paper's fitness is left out.\n\n"
        )
    parts.append(_section("Configuration", _configuration(study)))
    parts.append(_section("Made on", _made_on(study)))
    parts += _selection_section(val)
    found = findings(val)
    if found:
        across, title = _ablation_lines(runs_dir), "across the ablation"
        if not across:
            across, title = _replication_lines(runs_dir), "across the evolution seeds"
        header = ["finding (paper)", "paper", "this run", "holds?"] + ([title] if across else [])
        body = markdown_table(
            header,
            [
                [f["claim"], f["paper"], f["ours"], f"**{f['verdict']}**"]
                + ([across.get(f.get("key", "").partition(":")[0], "–")] if across else [])
                for f in found
            ],
        )
        parts.append(
            _section(
                "Findings of the paper, checked against this run",
                body + "\nEach verdict is computed from this run's data by the rule stated in docs/validation.md.\n",
            )
        )
    figs = val.path / "figures"
    evo = evolution_numbers(study.runs)
    ev_body = ""
    ev_figs = evolution_figure(study.runs, figs / "evolution") if figs.is_dir() else []
    for p in ev_figs:
        if p.suffix == ".png":
            ev_body += _img(p, runs_dir, "Figure 5: best fitness and genotype variation over generations")
    for p in archive_figure(study.runs, figs / "archive") if figs.is_dir() else []:
        if p.suffix == ".png":
            ev_body += _img(p, runs_dir, "The archive of behaviours: each cell's elite fitness (hetswarm plot archive)")
    if evo:
        ev_body += markdown_table(
            [
                "run",
                "generations",
                "best of gen. 0 (paper ≈ 0.3)",
                "final best-so-far",
                "generation reaching 90 % of the gain",
            ],
            [[k, v["generations"], f"{v['first']:.3f}", f"{v['final']:.3f}", v["reach90"]] for k, v in evo.items()],
        )
    if ev_body:
        parts.append(_section("Evolution (§7, Figure 5)", ev_body))
    parts += _validation_sections(runs_dir, val, figs)
    return "".join(parts)


def _configuration(study: ValidatedRun) -> str:
    body = ""
    manifest = study.validation.manifest
    if manifest:
        c = manifest.get("controller", {})
        t = manifest.get("training", {})
        fit = c.get("fitness")
        fit = (
            f", training fitness {fit:.4f} (median of its episodes)"
            if isinstance(fit, (int, float)) and fit == fit
            else ""
        )
        where = (
            f"run {c.get('run')}, generation {c.get('generation')}, candidate {c.get('candidate')}"
            if isinstance(c.get("run"), int) and c.get("run") >= 0
            else "a controller file, not from a recorded run"
        )
        if isinstance(manifest.get("elite"), str):
            where += f", the elite `--elite {manifest['elite']}` of the archive"
        body += (
            f"- Controller validated: {where}{fit}\n"
            f"- Training task: arena `{t.get('arena')}`, N = {t.get('n_robots')}, counts {t.get('counts')}, "
            f"r_dist {t.get('r_dist')}, episodes of {t.get('duration')} s in validation\n"
            f"- Controller kind `{t.get('controller', 'reservoir')}`, fitness `{t.get('fitness', 'light')}` "
            f"(hetswarm.model.controllers, hetswarm.model.fitness)\n"
            f"- Model `{manifest.get('model', t.get('model', 'paper'))}`: {_model_words(manifest.get('model', t.get('model', 'paper')))}\n"
            f"- Validation: {manifest.get('reps')} repetitions per condition, experiment seed {manifest.get('seed')}, "
            f"main regulator `{manifest.get('regulator', {}).get('label')}`\n"
        )
    timings = study.validation.timings
    if timings:
        body += (
            f"- Validation time (the last run that computed each experiment): {sum(timings.values()):.1f} s — "
            + ", ".join(f"{k} {v:.1f} s" for k, v in timings.items())
            + "\n"
        )
    if study.runs is not None:
        from hetswarm.evolve import optimisers

        config = study.runs.config  # parsed once, by RunDirectory.open: a config.toml that is not one is one line
        opt = config.optimiser
        body += (
            f'- Optimiser: {optimisers.label(config)} (`[optimiser] kind = "{opt.kind}"`, docs/optimisers.md): '
            f"{config.runs} run(s) × {opt.generations} generations × λ = {opt.popsize} × {opt.reps} episodes\n"
        )
        body += f"\nEvolution configuration (`config.toml`):\n\n```toml\n{study.runs.config_text.strip()}\n```\n"
    return body or "No configuration recorded.\n"


def _made_on(study: ValidatedRun) -> str:
    """Where the evolution and the validation were computed: one row per recorded session (hetswarm.machine)."""
    from hetswarm import machine

    rows, missing = [], []
    for label, root, record in (
        ("evolution", study.root, study.evolution_machine),  # a damaged record is one error line
        ("validation", study.validation.path, study.validation.machine),
    ):
        if record is None:
            missing.append(f"{label} (`{root}`)")
            continue
        for i, s in enumerate(record["sessions"]):
            v, cpu = s["versions"], s["cpu"]
            blas = "; ".join(
                dict.fromkeys(
                    f"{b.get('owner')}: {b.get('library')} {b.get('version')} ({b.get('kernel')})" for b in s["blas"]
                )
            )
            made = "made" if i == 0 and not record.get("unrecorded_before") else "resumed"
            rows.append(
                [f"{label}, {made}", machine.when(s), cpu.get("model"), blas or "–"]
                + [v.get(k, "–") for k in ("numpy", "numba", "cma", "scipy", "python", "hetswarm")]
                + [f"{s.get('os', {}).get('system')} {s.get('os', {}).get('release')}"]
            )
    body = ""
    if rows:
        header = ["directory", "when", "CPU", "BLAS (kernel)", "numpy", "numba", "cma", "scipy", "python", "hetswarm"]
        body = markdown_table(header + ["OS"], rows)
        body += (
            "\nThe numbers CMA-ES evolves depend on the BLAS kernel (docs/reliability.md); "
            "`hetswarm check` says how this machine differs from these.\n"
        )
    if missing:
        body += f"\nNot recorded for the {' and the '.join(missing)}: made by an older hetswarm.\n"
    return body


def _ablation_lines(runs_dir: Path) -> dict[str, str]:
    """Per finding key, "holds under: …" over the variants, when `runs_dir` is a variant of an
    ablation (`hetswarm ablate` writes its table beside the variants); {} otherwise."""
    from hetswarm.experiments.ablation import holds_under
    from hetswarm.experiments.study_dirs import AblationDirectory

    ablation = AblationDirectory.around(runs_dir)
    return holds_under(ablation.rows) if ablation is not None and ablation.rows else {}


def _replication_lines(runs_dir: Path) -> dict[str, str]:
    """Per finding key, "holds in k of n (fragile)" when `runs_dir` is a seed of a replication
    (`hetswarm replicate` writes its table beside the seeds, docs/replication.md); {} otherwise."""
    from hetswarm.experiments.study_dirs import ReplicationDirectory

    replication = ReplicationDirectory.around(runs_dir)
    found = replication.table["summary"].get("findings", {}) if replication is not None else {}
    return {k: f["text"] + (", **fragile**" if f["fragile"] else "") for k, f in found.items()}


def _model_words(name) -> str:
    """Which aspects follow the authors' released code (docs/fidelity.md), in words."""
    from hetswarm.model.fidelity import ASPECTS, Model

    try:
        model = Model.parse(name)
    except UserError:
        raise UserError(f"the validation's model {name!r} is not a model name hetswarm writes") from None
    if not model.released:
        return "the paper's text in every aspect (docs/fidelity.md)"
    released = [a for a in ASPECTS if a in model]
    return f"the authors' released code in {', '.join(released)}; the paper's text otherwise (docs/fidelity.md)"


def _selection_section(val: ValidationDirectory) -> list[str]:
    """Which controller is validated: the training pick and the reeval pick, re-tested on the same
    episodes (hetswarm.experiments.selection), and the training pick's selection bias."""
    sel = val.selection
    if sel is None:
        return []
    c = val.manifest.get("controller", {})
    validated = (c.get("run"), c.get("generation"), c.get("candidate")) if isinstance(c, dict) else None
    body = []
    for name, key in (
        ("training pick (highest training fitness)", sel.training_pick),
        ("reeval pick (best re-test mean)", sel.reeval_pick),
    ):
        r = sel.row(key)
        body.append(
            [
                name,
                r["run"],
                r["generation"],
                r["candidate"],
                f"{r['training_fitness']:.3f}",
                f"{r['retest_mean']:.3f} ± {r['retest_sd']:.3f} (N = {r['n']})",
                "**yes**" if tuple(key) == validated else "no",
            ]
        )
    tr = sel.row(sel.training_pick)
    s = sel.settings
    text = markdown_table(
        ["controller", "run", "generation", "candidate", "training fitness", "re-test mean ± sd", "validated"], body
    )
    text += (
        f"\nEach run's best {s.get('top')} candidates were re-tested on the same {s.get('reps')} fresh episodes "
        f"(seeds ({s.get('seed')}, {s.get('experiment')}, 0, rep), docs/validation.md). The training pick trained at "
        f"{tr['training_fitness']:.3f} and re-tests at {tr['retest_mean']:.3f}: a selection bias of "
        f"{tr['training_fitness'] - tr['retest_mean']:+.3f} (training fitness − re-test mean), from taking the "
        "maximum of many noisy training scores.\n"
    )
    return [_section("Which controller is validated", text)]


def _validation_sections(runs_dir: Path, val: ValidationDirectory, figs: Path) -> list[str]:
    out = []
    fig = lambda name, cap: _img(figs / f"{name}.png", runs_dir, cap) if (figs / f"{name}.png").is_file() else ""  # noqa: E731
    retest = val.summary_markdown("retest")
    if retest is not None:
        body = retest + "\n"
        body += fig(
            "retest",
            "Figure 7: light l_t (top) and order Φ_t (bottom), swarm (black) and per group; dotted lines at the snapshot times",
        )
        body += fig(
            "snapshots",
            "Figure 6: snapshots at the dotted times (field as background, group 0 green, group 1 red, source marked)",
        )
        still = figs / "retest_still.png"
        if not still.is_file() and val.trace is not None:
            from hetswarm.report.snapshots import render_still

            render_still(val.trace, still)
        body += fig("retest_still", "The re-test's last frame, with trails")
        for rel, what in (
            ("retest/retest.mp4", "Video of the re-test episode (MP4, 20× real time)"),
            ("retest/replay.html", "Replay of the re-test episode (HTML, opens offline)"),
        ):
            if val.file(rel) is not None:
                body += f"\n[{what}]({val.file(rel).relative_to(runs_dir).as_posix()})\n"
        out.append(_section("Re-test (§8.1, Figures 6 and 7)", body))
    for exp, title, figure, cap in (
        (
            "ratios",
            "Ratio × distance (§8.2, Table 3)",
            "ratios",
            "Table 3 as a heat-map: solid box best of the row, dashed not significantly different",
        ),
        ("regulator", "Regulator derived from the ratio table (§8.3)", None, ""),
        ("adaptive", "Adaptive controller at the training configuration (§8.4)", None, ""),
        ("periods", "Regulator period sweep (§8.4)", "periods", "Mean fitness ± sd against the regulator period"),
        (
            "scalability",
            "Scalability (§8.5)",
            "scalability",
            "Fixed 1:1 vs adaptive per swarm size; diamonds are means, crosses the paper's (N = 10, 20, 50 only); "
            "stars: t-test",
        ),
        (
            "robustness",
            "Robustness (§8.6)",
            "robustness",
            "Fixed 1:1 vs adaptive; diamonds are means, crosses the paper's; stars: t-test",
        ),
        ("aggregate", "Aggregate of scalability and robustness (§8.7)", None, ""),
        ("transfer", "Transfer to rigid-body physics (MuJoCo, docs/physics.md)", None, ""),
    ):
        body = val.summary_markdown(exp)
        if body is None:
            continue
        if exp == "regulator" and val.regulator is not None:  # (a damaged regulator is one error line)
            body += f"\n```toml\n{read_text(val.file('regulator/regulator.toml')).strip()}\n```\n"
        if figure:
            body += "\n" + fig(figure, cap)
        out.append(_section(title, body))
    return out


def write_report(study: ValidatedRun) -> tuple[Path, Path]:
    """Write ROOT/report.md and ROOT/report.html from an opened run directory and its validation
    (the figures first, redrawn from the data); return both paths."""
    from hetswarm.report.validation_figures import make_figures

    root, val = study.root, study.validation
    integrity.sweep_temp(val.path, recursive=True)
    integrity.sweep_temp(root)  # report.md / report.html of a killed report
    with integrity.writing(val.path, folder="figures"):  # the figures (and Figure 5, the still) are rewritten here
        make_figures(val)  # figures follow the data, also after a resumed or partial validation
        text = build_markdown(study)
    md, page = root / "report.md", root / "report.html"
    write_text(md, text)
    write_text(page, markdown_to_html(text, root))
    return md, page


def report_directory(runs_dir, validation_dir=None) -> tuple[Path, Path]:
    """`hetswarm report RUNS_DIR`: open the run directory and its validation (default RUNS_DIR/validation)
    once, then `write_report`."""
    runs_dir = Path(runs_dir)
    if not runs_dir.is_dir():
        raise UserError(f"runs directory {str(runs_dir)!r} does not exist")
    val = Path(validation_dir) if validation_dir is not None else runs_dir / "validation"
    # it reads the run directory (shared lock) and draws the validation's figures (exclusive): refused
    # while `evolve` or `validate` writes either (docs/reliability.md, "Two writers, one directory")
    again = "wait for it to finish, then run `hetswarm report` again"
    same = val.is_dir() and val.resolve() == runs_dir.resolve()  # one lock file: the writer's lock covers both
    with (
        locks.holding(runs_dir, "report", shared=True, hint=again) if not same else contextlib.nullcontext(),
        locks.holding(val, "report", hint=again) if val.is_dir() else contextlib.nullcontext(),
    ):
        return write_report(ValidatedRun.open(runs_dir, val))
