"""Evolution (SPEC §7, §9, docs/evolution.md): pycma settings, seeds, median, run directory, resume, CLI, figure."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hetswarm import UserError, integrity, run_batch
from hetswarm.cli import main
from hetswarm.config import load_config
from hetswarm.controller import SavedController
from hetswarm.evolve import finished_best, run_experiment, rundir
from hetswarm.evolve.directory import RunDirectory
from hetswarm.evolve.evaluate import LocalEvaluator, episode_keys, parse_dask
from hetswarm.evolve.loop import evaluate_generation
from hetswarm.evolve.optimisers import cma_es as cmaes
from hetswarm.evolve.optimisers.base import replay
from hetswarm.io import load_npz, save_npz, write_json
from hetswarm.model.controllers import draw_reservoirs
from hetswarm.model.task import Task
from hetswarm.seeds import generator, seed_sequence


def tiny(**over):
    """λ 6, 3 generations, 6 robots, 10 s episodes: a whole run in a fraction of a second."""
    base = {"n_robots": 6, "duration": 10.0, "popsize": 6, "generations": 3, "reps": 2, "runs": 2, "seed": 7}
    base.update(over)
    return load_config("smoke", base)


def cli(*args) -> int:
    try:
        main([str(a) for a in args])
    except SystemExit as exc:
        return int(exc.code or 0)
    return 0


def snapshot(folder: Path) -> dict[str, bytes]:
    """Every file under `folder` with its bytes: to show that nothing was touched."""
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def history(out: Path, run: int = 0) -> dict[str, np.ndarray]:
    return load_npz(rundir.run_path(out, run) / rundir.HISTORY)


def rerecord(out: Path) -> None:
    """Record the files as they are now (what `hetswarm check --accept` does), so that a test of the
    content checks behind the checksums reaches them."""
    integrity.accept(out, rundir.ROOT_FILES)
    for run in sorted((out / "runs").glob("run_*")):
        integrity.accept(run, rundir.RUN_FILES)


def started(out: Path, config) -> None:
    """A run directory whose run 0 is checkpointed with no generation finished."""
    rundir.create_out_dir(out, config)
    res = rundir.run_networks(config, 0)
    rundir.checkpoint(rundir.start_run(out, config, 0), config, res, rundir.History.empty(config), 0)


class CountingEvaluator(LocalEvaluator):
    def __init__(self):
        self.calls = 0

    def evaluate(self, *args):
        self.calls += 1
        return super().evaluate(*args)


@pytest.fixture(scope="module")
def finished(tmp_path_factory) -> tuple[Path, object]:
    """One uninterrupted tiny experiment of 2 runs, shared by the tests that only read it."""
    config = tiny()
    out = tmp_path_factory.mktemp("evolve") / "exp"
    run_experiment(config, out, quiet=True)
    return out, config


# --- pycma settings (§7) ------------------------------------------------------------------


def test_pycma_settings_are_specs():
    """§7: λ, σ0 1.0, BoundTransform on [−5, 5], seed NaN, a private randn, initial mean from the run seed."""
    config = load_config("paper")
    es = cmaes.new_strategy(config, run=4)
    assert es.popsize == 30 and es.sigma0 == 1.0
    assert es.opts["bounds"] == [-5.0, 5.0] and type(es.boundary_handler).__name__ == "BoundTransform"
    assert np.isnan(es.opts["seed"]) and es.opts["randn"] is not np.random.randn
    expected = generator(config.seed, 4, cmaes.MEAN_KEY).uniform(-1.0, 1.0, 36)
    assert np.array_equal(es.x0, expected) and np.array_equal(es.mean, expected)
    assert all(np.all(np.abs(x) <= 5.0) for x in es.ask())


def _asks(config, run, generations=4, disturb=False):
    es = cmaes.create(config, run)
    out = []
    for g in range(generations):
        if disturb:  # someone else using numpy's global RNG between generations
            np.random.seed(1000 + g)
            np.random.standard_normal(17)
        x = es.ask()
        es.tell(-np.sum(np.square(x), axis=1))
        out.append(x)
    return np.array(out)


def test_pycma_never_touches_numpys_global_rng():
    """§7, §9: seeding or drawing from np.random changes no sample, and pycma leaves np.random as it was."""
    config = tiny()
    np.random.seed(12345)
    before = np.random.get_state()[1].copy()
    clean = _asks(config, 0)
    assert np.array_equal(np.random.get_state()[1], before)
    np.random.seed(99)
    assert _asks(config, 0, disturb=True).tobytes() == clean.tobytes()
    assert _asks(config, 1).tobytes() != clean.tobytes()  # another run, another stream


def test_replay_reproduces_the_asks_and_rejects_a_changed_record():
    """§7: replaying the recorded tells into a fresh pycma gives the recorded genomes, bit for bit."""
    config = tiny()
    es = cmaes.create(config, 0)
    genomes, fitness = [], []
    for _ in range(3):
        x = es.ask()
        f = np.cos(np.sum(x, axis=1))
        es.tell(f)
        genomes.append(x), fitness.append(f)
    genomes, fitness = np.array(genomes), np.array(fitness)
    history = rundir.History(genomes, fitness[:, :, None], fitness)
    fresh = cmaes.create(config, 0)
    replay(fresh, history, "history")
    assert fresh.ask().tobytes() == es.ask().tobytes()
    genomes[2, 1, 5] = np.nextafter(genomes[2, 1, 5], np.inf)  # one bit off
    with pytest.raises(UserError, match="replaying generation 2 gives other genomes"):
        replay(cmaes.create(config, 0), rundir.History(genomes, fitness[:, :, None], fitness), "history")


# --- seeds, median, evaluation (§7, §9) -----------------------------------------------------


def test_candidate_fitness_is_the_median_of_its_repetitions():
    """§7: each candidate is evaluated in `reps` episodes; its fitness is their median."""

    class Fixed:
        def evaluate(self, task, networks, genomes, seed, keys, label):
            return keys[:, 3] * 10.0 + np.array([0.3, 0.1, 0.2] * (len(keys) // 3))  # candidate·10 + rep value

    config = tiny(reps=3)
    res = rundir.run_networks(config, 0)
    fit = evaluate_generation(Fixed(), config, res, np.zeros((6, config.genome_length)), 0, 0)
    assert fit.shape == (6, 3)
    assert np.allclose(np.median(fit, axis=1), np.arange(6) * 10 + 0.2)


def test_the_loop_records_the_median_of_three_repetitions_not_their_mean(tmp_path):
    """SPEC §7: a candidate's fitness is the median of its repetitions, through the loop itself. With 2
    repetitions the median is the mean, so this runs 3 and needs one candidate where the two differ."""
    config = tiny(reps=3, runs=1, generations=2)
    run_experiment(config, tmp_path / "r", quiet=True)
    h = history(tmp_path / "r")
    assert h["fitness_reps"].shape == (2, 6, 3)
    assert np.array_equal(h["fitness"], np.median(h["fitness_reps"], axis=2))
    assert np.any(h["fitness"] != h["fitness_reps"].mean(axis=2))  # else the median is not told from the mean
    best = SavedController.load(tmp_path / "r" / "best.json")
    assert best.fitness == h["fitness"].max()


def test_episode_keys_follow_the_seed_tree():
    """§7, §9: episode (candidate c, repetition j) of generation g in run r is keyed (r, 3, g, c, j)."""
    keys = episode_keys(run=2, generation=5, popsize=3, reps=2)
    assert keys.tolist() == [[2, 3, 5, c, j] for c in range(3) for j in range(2)]


def test_recorded_fitness_is_each_episode_rerun_alone(finished):
    """§9: fitness_reps[g, c, j] is the episode seeded by seed_sequence(s, r, 3, g, c, j), whatever the batch."""
    out, config = finished
    h = history(out, 1)
    res = rundir.run_networks(config, 1)
    g, c, j = 2, 4, 1
    alone = run_batch(config.to_task(), res, h["genomes"][g, c], [seed_sequence(config.seed, 1, 3, g, c, j)])
    assert alone.fitness[0] == h["fitness_reps"][g, c, j]
    assert np.array_equal(h["fitness"], np.median(h["fitness_reps"], axis=2))


def test_reservoirs_are_drawn_from_the_run_seed(finished):
    """§5, §9: run r's reservoirs are draw_reservoirs(generator(s, r, 0), K, hidden), saved with the run."""
    out, config = finished
    for run in range(config.runs):
        saved = load_npz(rundir.run_path(out, run) / rundir.RESERVOIRS)
        drawn = draw_reservoirs(generator(config.seed, run, 0), 2, 9)
        assert np.array_equal(saved["w1"], drawn.fixed["w1"]) and np.array_equal(saved["w2"], drawn.fixed["w2"])
    assert not np.array_equal(
        load_npz(rundir.run_path(out, 0) / "reservoirs.npz")["w1"],
        load_npz(rundir.run_path(out, 1) / "reservoirs.npz")["w1"],
    )


# --- the run directory (§7) --------------------------------------------------------------


def test_run_directory_holds_everything_of_the_layout(finished):
    """§7: config, reservoirs, full history, progress table, status, run bests and the overall best."""
    out, config = finished
    assert load_config(out / "config.toml") == config
    lam, reps, length = 6, 2, 36
    for run in range(2):
        folder = rundir.run_path(out, run)
        h = history(out, run)
        assert h["genomes"].shape == (3, lam, length) and h["fitness_reps"].shape == (3, lam, reps)
        assert h["fitness"].shape == (3, lam)
        assert json.loads((folder / "status.json").read_text()) == {
            "generations_done": 3,
            "generations": 3,
            "finished": True,
        }
        lines = (folder / "progress.csv").read_text().splitlines()
        assert lines[0] == "generation,best,mean,sd,best_so_far,genotype_sd_g0,genotype_sd_g1,genotype_sd"
        rows = np.array([[float(v) for v in line.split(",")] for line in lines[1:]])
        assert np.allclose(rows[:, 1], h["fitness"].max(1)) and np.allclose(rows[:, 2], h["fitness"].mean(1))
        assert np.allclose(rows[:, 4], np.maximum.accumulate(h["fitness"].max(1)))
        sd = h["genomes"].std(axis=1)
        assert np.allclose(rows[:, 5], sd[:, :18].mean(1)) and np.allclose(rows[:, 7], sd.mean(1))
        best = SavedController.load(folder / "best.json")
        assert best.fitness == h["fitness"].max() and best.run == run
        assert np.array_equal(best.genome, h["genomes"][best.generation, best.candidate])
        assert (
            best.task == Task(arena="circle", n_robots=6, counts=(3, 3), r_dist=1.0, duration=10.0) == config.to_task()
        )


def test_overall_best_is_the_highest_median_over_runs_and_generations(finished):
    """§7: the best controller is the candidate with the highest median fitness of all runs and generations."""
    out, config = finished
    overall = finished_best(out)
    top = max(history(out, r)["fitness"].max() for r in range(2))
    assert overall.fitness == top
    h = history(out, overall.run)
    assert h["fitness"][overall.generation, overall.candidate] == top
    assert np.array_equal(overall.networks.fixed["w1"], rundir.run_networks(config, overall.run).fixed["w1"])


def test_finished_best_refuses_a_directory_without_a_finished_run(tmp_path):
    config = tiny()
    started(tmp_path / "x", config)
    with pytest.raises(UserError, match="no run in .* has finished"):
        finished_best(tmp_path / "x")
    with pytest.raises(UserError, match="not a run directory"):
        finished_best(tmp_path)


# --- resume (§7) -------------------------------------------------------------------------


def cut_back(out: Path, config, run: int, generations: int) -> None:
    """Make run `run` look as if it stopped after `generations` (what a crash leaves)."""
    h = history(out, run)
    folder = rundir.run_path(out, run)
    save_npz(folder / "history.npz", compressed=False, **{k: v[:generations] for k, v in h.items()})
    write_json(folder / "status.json", {"generations_done": generations, "generations": 3, "finished": False})
    (out / "best.json").unlink(missing_ok=True)
    rerecord(out)


def test_resume_ends_bit_identical_to_the_uninterrupted_run(finished, tmp_path):
    """§7: a run stopped after generation 1 and resumed gives the same genomes and fitnesses, bit for bit."""
    out, config = finished
    copy = tmp_path / "copy"
    for rel, data in snapshot(out).items():
        (copy / rel).parent.mkdir(parents=True, exist_ok=True)
        (copy / rel).write_bytes(data)
    cut_back(copy, config, 0, 1)
    cut_back(copy, config, 1, 0)
    counting = CountingEvaluator()
    run_experiment(config, copy, quiet=True, evaluator=counting)
    assert counting.calls == 2 + 3  # only the missing generations were evaluated
    for name in (
        "runs/run_000/history.npz",
        "runs/run_001/history.npz",
        "runs/run_000/progress.csv",
        "runs/run_001/best.json",
        "best.json",
    ):
        assert (copy / name).read_bytes() == (out / name).read_bytes(), name


def test_finished_runs_are_not_redone(finished, capsys):
    out, config = finished
    before = snapshot(out / "runs")
    counting = CountingEvaluator()
    run_experiment(config, out, quiet=True, evaluator=counting)
    assert counting.calls == 0 and snapshot(out / "runs") == before
    assert "run 0: already finished" in capsys.readouterr().out


def test_resume_refuses_another_config_and_touches_nothing(finished):
    out, config = finished
    before = snapshot(out)
    with pytest.raises(UserError, match=r"made with another config \(optimiser\.popsize: 6 → 8\)"):
        run_experiment(tiny(popsize=8), out, quiet=True)
    assert snapshot(out) == before


@pytest.mark.parametrize(
    "damage, match",
    [
        (lambda p: p.write_bytes(p.read_bytes()[: len(p.read_bytes()) // 2]), r"cannot read .*history\.npz"),
        (lambda p: p.write_bytes(b"garbage"), r"cannot read .*history\.npz"),
        (
            lambda p: save_npz(
                p, genomes=np.zeros((1, 6, 36)), fitness_reps=np.ones((1, 6, 2)), fitness=np.zeros((1, 6))
            ),
            r"not the median of its repetitions",
        ),
        (
            lambda p: save_npz(
                p, genomes=np.zeros((1, 5, 36)), fitness_reps=np.ones((1, 5, 2)), fitness=np.ones((1, 5))
            ),
            r"do not fit λ=6",
        ),
        (
            lambda p: save_npz(
                p, genomes=np.zeros((1, 6, 36)), fitness_reps=np.ones((1, 6, 2)), fitness=np.ones((1, 6))
            ),
            r"status\.json records 2: the history is truncated",
        ),
        (lambda p: p.unlink(), r"holds 0 generations but status\.json records 2"),
    ],
)
def test_a_damaged_history_is_reported_not_restarted(tmp_path, damage, match):
    """A truncated or corrupted history is an error naming the file; nothing is rewritten."""
    config = tiny(runs=1)
    out = tmp_path / "exp"
    run_experiment(config, out, quiet=True)
    write_json(rundir.run_path(out, 0) / "status.json", {"generations_done": 2, "generations": 3, "finished": False})
    damage(rundir.run_path(out, 0) / "history.npz")
    rerecord(out)
    before = snapshot(out)
    with pytest.raises(UserError, match=match):
        run_experiment(config, out, quiet=True)
    assert snapshot(out) == before
    assert (
        cli(
            "evolve",
            "smoke",
            "--out",
            out,
            "--duration",
            10,
            "--popsize",
            6,
            "--generations",
            3,
            "--runs",
            1,
            "--seed",
            7,
            "--groups",
            "3,3",
        )
        == 2
    )
    assert snapshot(out) == before


def test_a_record_that_does_not_replay_is_refused(tmp_path):
    """§7: the replayed asks must equal the recorded genomes; another record is not silently continued."""
    config = tiny(runs=1)
    out = tmp_path / "exp"
    run_experiment(config, out, quiet=True)
    h = history(out)
    h["genomes"][1, 0, 0] += 1e-12
    save_npz(rundir.run_path(out, 0) / "history.npz", **h)
    rerecord(out)
    with pytest.raises(UserError, match="replaying generation 1 gives other genomes"):
        run_experiment(config, out, quiet=True)


# --- K, CLI, bad input ----------------------------------------------------------------------


@pytest.mark.parametrize("groups, counts", [("1", [20]), ("3", [7, 7, 6]), ("5,15", [5, 15])])
def test_homogeneous_and_three_group_swarms_evolve(tmp_path, groups, counts):
    """§5: K = 1 (the homogeneous baseline) and K = 3 work end to end; genomes are 18·K long."""
    out = tmp_path / "k"
    assert (
        cli(
            "evolve",
            "smoke",
            "--out",
            out,
            "--duration",
            10,
            "--groups",
            groups,
            "--popsize",
            6,
            "--generations",
            2,
            "-q",
        )
        == 0
    )
    config = load_config(out / "config.toml")
    assert config.task.counts == counts and config.controller.n_groups == len(counts)
    k = len(counts)
    assert history(out)["genomes"].shape == (2, 6, 18 * k)
    header = (rundir.run_path(out, 0) / "progress.csv").read_text().splitlines()[0]
    assert header.endswith(",".join(f"genotype_sd_g{i}" for i in range(k)) + ",genotype_sd")
    assert finished_best(out).networks.n_groups == k
    assert cli("plot", "evolution", out) == 0 and (out / "evolution.pdf").exists()


def test_tiny_config_end_to_end_through_the_cli(tmp_path, capsys):
    """`hetswarm evolve my.toml` runs, prints a summary per run, and `plot evolution` draws Figure 5."""
    path = tmp_path / "my.toml"
    path.write_text(tiny(runs=2, name="tiny").to_toml())
    out = tmp_path / "runs" / "tiny"
    assert cli("evolve", path, "--out", out) == 0
    captured = capsys.readouterr()
    assert captured.out.count("run ") >= 2 and "best of 2 runs: fitness" in captured.out
    assert "generation 3/3" in captured.err  # not a terminal: plain log lines, no bar
    assert finished_best(out).fitness > 0
    assert cli("plot", "evolution", out, "-o", tmp_path / "fig5") == 0
    assert (tmp_path / "fig5.png").stat().st_size > 10_000 and (tmp_path / "fig5.pdf").read_bytes()[:4] == b"%PDF"
    assert cli("plot", "evolution", out) == 0 and (out / "evolution.png").exists()


def test_quiet_prints_only_the_summaries(tmp_path, capsys):
    assert cli("evolve", "smoke", "--out", tmp_path / "q", "--duration", 10, "--generations", 2, "--quiet") == 0
    captured = capsys.readouterr()
    assert captured.err == "" and captured.out.splitlines()[0].startswith("run 0: best fitness")


def test_default_out_is_runs_slash_config_name(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert cli("evolve", "--preset", "smoke", "--duration", 10, "--generations", 1, "-q") == 0
    assert (tmp_path / "runs" / "smoke" / "best.json").is_file()


@pytest.mark.parametrize(
    "args, match",
    [
        (["--popsize", 1], "optimiser.popsize"),
        (["--reps", 0], "optimiser.reps"),
        (["--generations", 0], "optimiser.generations"),
        (["--groups", "5,5"], "sum to 10, not to the 20 robots"),
        (["--groups", "x"], "--groups must be"),
        (["--dask", "local:0"], "positive number of workers"),
        (["--preset", "paper"], "either a config file or --preset"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(tmp_path, capsys, args, match):
    """Bad input: one-line error, exit code 2, nothing written."""
    out = tmp_path / "never"
    assert cli("evolve", "smoke", "--out", out, *args) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and match in err and err.count("\n") == 1
    assert not out.exists()


def test_no_config_and_unknown_keys_in_a_file_are_errors(tmp_path, capsys):
    assert cli("evolve") == 2
    bad = tmp_path / "bad.toml"
    bad.write_text('name = "b"\n[optimiser]\npopsize = 6\nmutation = 0.1\n')
    assert cli("evolve", bad, "--out", tmp_path / "o") == 2
    err = capsys.readouterr().err
    assert "give a config TOML file or --preset" in err and "unknown key 'optimiser.mutation'" in err


def test_output_path_that_is_a_file_is_refused(tmp_path, capsys):
    target = tmp_path / "file.txt"
    target.write_text("mine")
    assert cli("evolve", "smoke", "--out", target) == 2
    assert "is a file, not a directory" in capsys.readouterr().err and target.read_text() == "mine"


def test_a_foreign_non_empty_folder_is_refused(tmp_path, capsys):
    (tmp_path / "notes.txt").write_text("mine")
    assert cli("evolve", "smoke", "--out", tmp_path) == 2
    assert "not a hetswarm run directory" in capsys.readouterr().err
    assert [p.name for p in tmp_path.iterdir()] == ["notes.txt"]


def test_unreachable_dask_scheduler_is_a_clear_error(tmp_path, capsys):
    """An unreachable scheduler is a one-line error, exit 2, and no run directory appears."""
    out = tmp_path / "d"
    assert cli("evolve", "smoke", "--out", out, "--dask", "tcp://127.0.0.1:9", "--dask-timeout", 1) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: cannot reach Dask scheduler at 'tcp://127.0.0.1:9'") and not out.exists()


def test_dask_spec_parsing():
    assert parse_dask("local:3") == ("local", 3) and parse_dask("tcp://10.0.0.1:8786") == (
        "address",
        "tcp://10.0.0.1:8786",
    )
    with pytest.raises(UserError):
        parse_dask("local:two")


def test_evolution_figure_needs_a_generation(tmp_path):
    started(tmp_path / "e", tiny())
    with pytest.raises(UserError, match="no generation recorded yet"):
        from hetswarm.report.evolution_figure import plot_evolution

        plot_evolution(RunDirectory.open(tmp_path / "e"), tmp_path / "fig")


def test_evolution_curves_average_over_runs(finished):
    """Figure 5: per generation, the population mean, sd and maximum averaged over runs; sd of the best run."""
    from hetswarm.report.evolution_figure import evolution_curves

    out, config = finished
    curves = evolution_curves(RunDirectory.open(out))
    fits = np.stack([history(out, r)["fitness"] for r in range(2)])
    assert np.allclose(curves["mean"], fits.mean(axis=2).mean(axis=0))
    assert np.allclose(curves["best"], fits.max(axis=2).mean(axis=0))
    assert np.allclose(curves["sd"], fits.std(axis=2).mean(axis=0))
    best_run = int(np.argmax(fits.max(axis=(1, 2))))
    assert int(curves["best_run"]) == best_run
    assert np.allclose(curves["genotype_sd"], rundir.genotype_sd(history(out, best_run)["genomes"], 2))


def test_progress_bars_on_a_terminal_do_not_break_the_run(tmp_path):
    """Progress: with a (forced) terminal the rich bars render; the run's results are unchanged."""
    import io

    from rich.console import Console

    from hetswarm.evolve.directory import RunDirectory
    from hetswarm.evolve.loop import run_one
    from hetswarm.evolve.progress import EvolutionProgress

    config = tiny(runs=1)
    run_experiment(config, tmp_path / "plain", quiet=True)
    progress = EvolutionProgress(quiet=False)
    buffer = io.StringIO()
    progress.err, progress.live = Console(file=buffer, force_terminal=True, width=120), True
    bars = RunDirectory.prepare(tmp_path / "bars", config).create()
    with progress:
        run_one(bars.runs[0], LocalEvaluator(), progress)
    assert "run   0" in buffer.getvalue() and "3/3" in buffer.getvalue()
    assert history(tmp_path / "bars")["genomes"].tobytes() == history(tmp_path / "plain")["genomes"].tobytes()


def test_a_second_evolve_on_the_same_directory_is_refused(finished):
    """Two processes writing one run directory would interleave checkpoints: the second is refused."""
    out, config = finished
    held = rundir.lock(out)
    try:
        with pytest.raises(UserError, match=r"another `hetswarm evolve` \(pid \d+\) is writing"):
            run_experiment(config, out, quiet=True)
    finally:
        held.close()


@settings(max_examples=8, deadline=None)
@given(cuts=st.lists(st.integers(1, 11), max_size=4, unique=True), order=st.randoms(use_true_random=False))
def test_any_chunking_of_a_generation_gives_the_same_fitness(cuts, order):
    """§9: a generation split in chunks (as over Dask), run in any order, gives the one-batch numbers."""
    from hetswarm.evolve.evaluate import episode_fitness

    config = tiny(duration=2.0)
    res = rundir.run_networks(config, 0)
    genomes = np.repeat(generator(3).uniform(-1, 1, (6, 36)), 2, axis=0)
    keys = episode_keys(0, 4, 6, 2)
    whole = episode_fitness(config.to_task().to_dict(), res.to_dict(), genomes, config.seed, keys)
    parts = np.split(np.arange(12), sorted(cuts))
    order.shuffle(parts)
    got = np.empty(12)
    for idx in parts:
        got[idx] = episode_fitness(config.to_task().to_dict(), res.to_dict(), genomes[idx], config.seed, keys[idx])
    assert got.tobytes() == whole.tobytes()
