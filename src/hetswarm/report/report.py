"""`report.md` and a self-contained `report.html` of a run directory: evolution + validation (SPEC §7, §8, §10).

Before it reads anything, the report verifies the run directory and the validation directory against
their checksums (issue 8); a file that is damaged anyway (e.g. accepted with `hetswarm check --accept`)
is one UserError line naming it, never a number averaged around it.
"""

from __future__ import annotations

import base64
import contextlib
import csv
import datetime as _dt
import html
import re
from pathlib import Path

import numpy as np

from hetswarm import integrity, locks
from hetswarm.errors import UserError
from hetswarm.experiments.findings import findings
from hetswarm.experiments.tidy import markdown_table
from hetswarm.io import read_json, read_text, write_text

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


TITLE = "Emergence of specialized Collective Behaviors in Evolving Heterogeneous Swarms — reproduction report"


def evolution_numbers(runs_dir: Path) -> dict | None:
    """Per run, from progress.csv: best of generation 0, final best-so-far, and when 90 % of it was reached."""
    out = {}
    for path in sorted((runs_dir / "runs").glob("run_*/progress.csv")):
        rows = read_progress(path)
        if not rows:
            continue
        best = np.array([float(r["best_so_far"]) for r in rows])
        first = float(rows[0]["best"])
        reach = int(np.argmax(best >= first + 0.9 * (best[-1] - first))) if best[-1] > first else 0
        out[path.parent.name] = {"first": first, "final": float(best[-1]), "generations": len(rows), "reach90": reach}
    return out or None


def evolution_figure(runs_dir: Path, stem: Path) -> list[Path]:
    """Figure 5 (hetswarm.report.evolution_figure), when the run directory has runs (else nothing)."""
    from hetswarm.report.evolution_figure import plot_evolution as plot

    if not (runs_dir / "runs").is_dir():
        return []
    result = plot(runs_dir, stem)
    paths = [Path(p) for p in (result if isinstance(result, (list, tuple)) else [result]) if p is not None]
    return [p for p in paths if p.is_file()]


def archive_figure(runs_dir: Path, stem: Path) -> list[Path]:
    """The quality-diversity archive as a heat-map (hetswarm plot archive), for a kind that keeps one."""
    from hetswarm.evolve import archive, rundir
    from hetswarm.report.archive_figure import plot_archive

    if not (runs_dir / rundir.CONFIG).is_file():
        return []
    config = rundir.saved_config(runs_dir)
    if not (archive.has_archive(config) and archive.recorded_runs(runs_dir, config)):
        return []
    return [Path(p) for p in plot_archive(runs_dir, stem)]


def _img(path: Path, base: Path, caption: str) -> str:
    return f"![{caption}]({path.relative_to(base).as_posix()})\n\n*{caption}*\n\n"


def _section(title: str, body: str) -> str:
    return f"## {title}\n\n{body.strip()}\n\n"


def _table_md(path: Path) -> str:
    """A summary.md without its heading line."""
    text = read_text(path)
    return "\n".join(line for line in text.splitlines() if not line.startswith("# ")).strip() + "\n"


def build_markdown(runs_dir: Path, val: Path) -> str:
    """The report as Markdown; images are paths relative to `runs_dir`."""
    parts = [
        f"# {TITLE}\n\n",
        f"Run directory `{runs_dir}`, validation `{val}`; generated {_dt.datetime.now(_dt.UTC):%Y-%m-%d %H:%M} UTC "
        "by hetswarm. Numbers in brackets, or in the *paper* columns, are the paper's (SPEC §10). Physics differ "
        "on purpose (SPEC §11: kinematic model instead of Isaac Gym), so numbers compare in kind, not exactly.\n\n",
    ]
    parts.append(_section("Configuration", _configuration(runs_dir, val)))
    parts.append(_section("Made on", _made_on(runs_dir, val)))
    parts += _selection_section(val)
    found = findings(val, runs_dir)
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
    figs = val / "figures"
    evo = evolution_numbers(runs_dir)
    ev_body = ""
    ev_figs = evolution_figure(runs_dir, figs / "evolution") if figs.is_dir() else []
    for p in ev_figs:
        if p.suffix == ".png":
            ev_body += _img(p, runs_dir, "Figure 5: best fitness and genotype variation over generations")
    for p in archive_figure(runs_dir, figs / "archive") if figs.is_dir() else []:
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


def _configuration(runs_dir: Path, val: Path) -> str:
    body = ""
    manifest = read_json(val / "manifest.json") if (val / "manifest.json").is_file() else {}
    if not isinstance(manifest, dict) or not all(
        isinstance(manifest.get(k, {}), dict) for k in ("controller", "training", "regulator")
    ):
        raise UserError(f"{str(val / 'manifest.json')!r} is damaged: not the settings hetswarm writes")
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
    timings = read_json(val / "timings.json") if (val / "timings.json").is_file() else {}
    if not isinstance(timings, dict) or not all(
        isinstance(v, (int, float)) and np.isfinite(v) for v in timings.values()
    ):
        raise UserError(f"{str(val / 'timings.json')!r} is damaged: not a table of seconds per experiment")
    if timings:
        body += (
            f"- Validation time (last run of each experiment): {sum(timings.values()):.1f} s — "
            + ", ".join(f"{k} {v:.1f} s" for k, v in timings.items())
            + "\n"
        )
    cfg = runs_dir / "config.toml"
    if cfg.is_file():
        from hetswarm.evolve import optimisers
        from hetswarm.evolve.rundir import saved_config

        config = saved_config(runs_dir)  # a config.toml that is not the resolved config is one error line, not a table
        opt = config.optimiser
        body += (
            f'- Optimiser: {optimisers.label(config)} (`[optimiser] kind = "{opt.kind}"`, docs/optimisers.md): '
            f"{config.runs} run(s) × {opt.generations} generations × λ = {opt.popsize} × {opt.reps} episodes\n"
        )
        body += f"\nEvolution configuration (`config.toml`):\n\n```toml\n{read_text(cfg).strip()}\n```\n"
    return body or "No configuration recorded.\n"


def _made_on(runs_dir: Path, val: Path) -> str:
    """Where the evolution and the validation were computed: one row per recorded session (hetswarm.machine)."""
    from hetswarm import machine

    rows, missing = [], []
    for label, root in (("evolution", runs_dir), ("validation", val)):
        record = machine.read(root)  # a damaged record is one error line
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
    from hetswarm.experiments.ablation import holds_under, read_table

    rows = read_table(Path(runs_dir).parent)
    return holds_under(rows) if rows else {}


def _replication_lines(runs_dir: Path) -> dict[str, str]:
    """Per finding key, "holds in k of n (fragile)" when `runs_dir` is a seed of a replication
    (`hetswarm replicate` writes its table beside the seeds, docs/replication.md); {} otherwise."""
    from hetswarm.experiments.replication import read_table

    data = read_table(Path(runs_dir).parent)
    found = data["summary"].get("findings", {}) if data else {}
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


def _selection_section(val: Path) -> list[str]:
    """Which controller is validated: the training pick and the reeval pick, re-tested on the same
    episodes (hetswarm.experiments.selection), and the training pick's selection bias."""
    from hetswarm.experiments.selection import read_selection

    sel = read_selection(val)
    if sel is None:
        return []
    manifest = read_json(val / "manifest.json") if (val / "manifest.json").is_file() else {}
    c = manifest.get("controller", {}) if isinstance(manifest, dict) else {}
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


def _validation_sections(runs_dir: Path, val: Path, figs: Path) -> list[str]:
    out = []
    fig = lambda name, cap: _img(figs / f"{name}.png", runs_dir, cap) if (figs / f"{name}.png").is_file() else ""  # noqa: E731
    if (val / "retest" / "summary.md").is_file():
        body = _table_md(val / "retest" / "summary.md") + "\n"
        body += fig(
            "retest",
            "Figure 7: light l_t (top) and order Φ_t (bottom), swarm (black) and per group; dotted lines at the snapshot times",
        )
        body += fig(
            "snapshots",
            "Figure 6: snapshots at the dotted times (field as background, group 0 green, group 1 red, source marked)",
        )
        still = figs / "retest_still.png"
        if not still.is_file() and (val / "retest" / "trace.npz").is_file():
            from hetswarm.report.snapshots import render_still
            from hetswarm.sim.batch import load_trace

            render_still(load_trace(val / "retest" / "trace.npz"), still)
        body += fig("retest_still", "The re-test's last frame, with trails")
        if (val / "retest" / "retest.mp4").is_file():
            body += f"\n[Video of the re-test episode (MP4, 20× real time)]({(val / 'retest' / 'retest.mp4').relative_to(runs_dir).as_posix()})\n"
        if (val / "retest" / "replay.html").is_file():
            body += f"\n[Replay of the re-test episode (HTML, opens offline)]({(val / 'retest' / 'replay.html').relative_to(runs_dir).as_posix()})\n"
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
    ):
        path = val / exp / "summary.md"
        if not path.is_file():
            continue
        body = _table_md(path)
        if exp == "regulator" and (val / "regulator" / "regulator.toml").is_file():
            from hetswarm.experiments.regulator import load_regulator

            load_regulator(val / "regulator" / "regulator.toml")  # a damaged regulator is one error line
            body += f"\n```toml\n{read_text(val / 'regulator' / 'regulator.toml').strip()}\n```\n"
        if figure:
            body += "\n" + fig(figure, cap)
        out.append(_section(title, body))
    return out


def _embed_images(page: str, base: Path) -> str:
    """Replace every local <img src> by a base64 data URL, so the page needs nothing else."""

    def repl(match):
        src = html.unescape(match.group(1))
        path = base / src
        if src.startswith("data:") or not path.is_file():
            return match.group(0)
        kind = "png" if path.suffix == ".png" else path.suffix.lstrip(".")
        data = base64.b64encode(path.read_bytes()).decode()
        return f'src="data:image/{kind};base64,{data}"'

    return re.sub(r'src="([^"]+)"', repl, page)


CSS = """body{font-family:system-ui,-apple-system,'Segoe UI',sans-serif;max-width:60rem;margin:2rem auto;padding:0 1rem;
line-height:1.45;color:#111}table{border-collapse:collapse;margin:0.8rem 0;font-size:0.9rem}th,td{border:1px solid #bbb;
padding:0.25rem 0.55rem;text-align:left}th{background:#f2f2f2}img{max-width:100%}pre{background:#f6f6f6;padding:0.7rem;
overflow-x:auto;font-size:0.8rem}em{color:#444}"""


def wide_page(text: str, base: Path, title: str) -> str:
    """`markdown_to_html` with `title` first in the page's title and a wider column, for wide tables."""
    page = markdown_to_html(text, base)
    return page.replace("<title>", f"<title>{title} — ", 1).replace("max-width:60rem", "max-width:96rem", 1)


def markdown_to_html(text: str, base: Path) -> str:
    """A self-contained HTML page of the Markdown report (no scripts, no network, images inline)."""
    from markdown_it import MarkdownIt

    body = MarkdownIt("commonmark", {"html": False}).enable("table").render(text)
    page = (
        f'<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8"><title>{html.escape(TITLE)}</title>'
        f"<style>{CSS}</style></head><body>\n{body}</body></html>\n"
    )
    return _embed_images(page, base)


def write_report(runs_dir, validation_dir=None) -> tuple[Path, Path]:
    """Write RUNS_DIR/report.md and RUNS_DIR/report.html from the run and its validation; return both paths."""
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
        return _write_report(runs_dir, val)


def _write_report(runs_dir: Path, val: Path) -> tuple[Path, Path]:
    from hetswarm.evolve.rundir import integrity_scopes
    from hetswarm.experiments.validate import MANIFEST
    from hetswarm.report.validation_figures import make_figures

    # issue 8: every file read is the one hetswarm wrote, or the report is refused
    integrity.require(integrity_scopes(runs_dir) + [(val, (MANIFEST,))], runs_dir)
    if not (val / MANIFEST).is_file():
        raise UserError(f"no validation results in {str(val)!r}; run `hetswarm validate {runs_dir}` first")
    try:
        val.resolve().relative_to(runs_dir.resolve())
    except ValueError:
        raise UserError(
            f"the validation directory {str(val)!r} must lie inside {str(runs_dir)!r} for the report's links"
        ) from None
    integrity.sweep_temp(val, recursive=True)
    integrity.sweep_temp(runs_dir)  # report.md / report.html of a killed report
    with integrity.writing(val, folder="figures"):  # the figures (and Figure 5, the still) are rewritten here
        make_figures(val)  # figures follow the data, also after a resumed or partial validation
        text = build_markdown(runs_dir, val)
    md, page = runs_dir / "report.md", runs_dir / "report.html"
    write_text(md, text)
    write_text(page, markdown_to_html(text, runs_dir))
    return md, page
