"""`[optimiser] kind = "evosax"` (docs/optimisers.md): evosax's strategies behind the ask / tell interface, state saved exactly."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import run_cli
from hetswarm.config import load_config
from hetswarm.errors import UserError
from hetswarm.evolve import optimisers, run_experiment, rundir
from hetswarm.evolve.optimisers import evosax_es
from hetswarm.io import load_npz

HANDFUL = ("SNES", "Open_ES", "Sep_CMA_ES", "xNES", "CMA_ES", "DifferentialEvolution", "PSO")
TARGET = 0.7  # the toy problem's optimum: every coordinate 0.7


def config(strategy="SNES", **extra):
    return load_config(
        "smoke", {"optimiser.kind": "evosax", "optimiser.strategy": strategy, "popsize": 8, "seed": 4, **extra}
    )


def toy(x: np.ndarray) -> np.ndarray:
    """A fitness to maximise, highest at TARGET."""
    return -np.sum((x - TARGET) ** 2, axis=1)


def drive(opt, generations: int):
    """Ask / tell on the toy problem; the History of what was asked and told."""
    genomes, fitness = [], []
    for _ in range(generations):
        x = opt.ask()
        f = toy(x)
        opt.tell(f)
        genomes.append(x), fitness.append(f)
    genomes, fitness = np.array(genomes), np.array(fitness)
    return rundir.History(genomes, fitness[:, :, None], fitness)


def restored(cfg, history, files, tmp_path):
    """A fresh optimiser resumed from the bytes `state_files` wrote."""
    path = tmp_path / evosax_es.STATE_FILE
    path.write_bytes(files[evosax_es.STATE_FILE])
    fresh = optimisers.create(cfg, 0)
    fresh.resume(history, {evosax_es.STATE_FILE: load_npz(path)}, "history.npz")
    return fresh


@pytest.mark.parametrize("strategy", HANDFUL)
def test_a_handful_of_strategies_run_and_resume_from_their_saved_state_exactly(strategy, tmp_path):
    """Each strategy asks λ genomes within the bounds; its state written after a
    generation and read back into a fresh optimiser asks exactly what the live one asks next."""
    cfg = config(strategy)
    live = optimisers.create(cfg, 0)
    history = drive(live, 3)
    assert history.genomes.shape == (3, 8, cfg.genome_length) and history.genomes.dtype == np.float64
    assert np.all(np.abs(history.genomes) <= 5.0)
    fresh = restored(cfg, history, live.state_files(history), tmp_path)
    assert fresh.ask().tobytes() == live.ask().tobytes()


def test_the_strategy_is_told_to_maximise():
    """§7: hetswarm maximises fitness and evosax minimises; it is told −f, so the toy optimum is approached."""
    opt = optimisers.create(config("SNES", **{"optimiser.sigma0": 0.3}), 0)
    history = drive(opt, 40)
    assert history.fitness[-5:].max() > history.fitness[:5].max() + 1.0


def test_the_same_seed_gives_the_same_run_and_another_run_another():
    """§9: every JAX key comes from (seed, run, OPTIMISER_KEY, …): two optimisers of run 0 ask the same genomes."""
    a, b, c = (optimisers.create(config("Sep_CMA_ES"), run) for run in (0, 0, 1))
    ga, gb, gc = drive(a, 3).genomes, drive(b, 3).genomes, drive(c, 3).genomes
    assert ga.tobytes() == gb.tobytes() and ga.tobytes() != gc.tobytes()


def test_sigma0_and_hyper_parameters_reach_the_strategy():
    """A strategy's own hyper-parameters are passed through; σ0 is its std_init (or Open_ES's std)."""
    opt = optimisers.create(config("SNES", **{"optimiser.sigma0": 0.25, "optimiser.params": {"lr_std_init": 0.2}}), 0)
    assert float(opt.params.std_init) == 0.25 and float(opt.params.lr_std_init) == 0.2
    spread = []
    for sigma in (0.1, 1.0):
        opt = optimisers.create(config("Open_ES", **{"optimiser.sigma0": sigma}), 0)
        spread.append((opt.ask() - np.asarray(opt.mean)).std())
    assert 0.05 < spread[0] < 0.2 and 0.5 < spread[1] < 2.0


def test_names_are_matched_loosely_and_the_label_names_the_strategy():
    """`OpenES` (evosax < 0.2's spelling) is Open_ES; the report and the log name the strategy."""
    assert evosax_es.strategy_class("OpenES").__name__ == "Open_ES"
    assert evosax_es.strategy_class("sep_cma_es").__name__ == "Sep_CMA_ES"
    assert optimisers.label(config("xNES")).startswith("xNES (evosax ")


@pytest.mark.parametrize(
    "extra, message",
    [
        ({"optimiser.strategy": "Nope"}, "unknown evosax strategy 'Nope'; valid: ARS, "),
        ({"optimiser.strategy": "RandomSearch"}, "RandomSearch is not supported: it needs a sampling function"),
        ({"optimiser.params": {"lr": 0.1}}, "SNES has no hyper-parameter 'lr'; valid: lr_std_init, std_init, weights"),
        ({"optimiser.params": {"weights": [1.0, 2.0]}}, "hyper-parameter 'weights' of SNES has shape (8,), got (2,)"),
        ({"optimiser.options": {"foo": 1}}, "SNES takes no option 'foo'; valid: none"),
        ({"optimiser.params": {"std_init": "big"}}, "'std_init' of SNES must be a number or a list of numbers"),
        (
            {"optimiser.strategy": "Open_ES", "optimiser.options": {"use_antithetic_sampling": 1}},
            "option 'use_antithetic_sampling' of Open_ES must be bool, got 1",
        ),
        ({"optimiser.optimizer": {"name": "adam", "learning_rate": "x"}}, "optimizer.learning_rate must be a number"),
        ({"optimiser.optimizer": {"name": "nadamw2"}}, "optimizer.name must name an optax optimiser"),
        ({"optimiser.strategy": "Open_ES", "popsize": 7}, "Open_ES with popsize 7: Population size must be even"),
        ({"optimiser.strategy": "SV_CMA_ES"}, "SV_CMA_ES is not supported: it evolves several populations"),
    ],
)
def test_a_bad_strategy_or_setting_is_one_line_and_nothing_is_written(tmp_path, capsys, extra, message):
    """What only evosax can judge is refused before the run directory is made: one line, exit 2."""
    path = tmp_path / "bad.toml"
    path.write_text(config(**extra).to_toml())
    out = tmp_path / "out"
    code, _, err = run_cli(capsys, "evolve", str(path), "--out", str(out), "--quiet")
    err = err.strip()
    assert code == 2 and message in err and "\n" not in err and "Traceback" not in err
    assert not out.exists()


def test_an_option_of_another_kind_lists_the_kinds_own():
    """Options are validated per kind (a discriminated union): sigma0's neighbour `strategy` is not CMA-ES's."""
    with pytest.raises(UserError, match=r"unknown key 'optimiser.strategy' for optimiser kind 'cma'; valid: kind, pop"):
        load_config("smoke", {"optimiser.strategy": "SNES"})
    with pytest.raises(UserError, match=r"unknown optimiser kind 'evosaxx'; valid: cma, evosax"):
        load_config("smoke", {"optimiser.kind": "evosaxx"})


def test_a_missing_or_foreign_saved_state_refuses_to_resume(tmp_path):
    """§7: a run with recorded generations resumes only from the state written with them."""
    cfg = config("SNES", **{"generations": 2, "duration": 2.0, "popsize": 4, "reps": 1})
    out = tmp_path / "run"
    run_experiment(cfg, out, quiet=True)
    history = rundir.load_history(out / "runs/run_000/history.npz", cfg)
    fresh = optimisers.create(cfg, 0)
    with pytest.raises(UserError, match="optimiser.npz beside it is missing"):
        fresh.resume(history, {}, "history.npz")
    state = load_npz(out / "runs/run_000/optimiser.npz")
    state["generation"] = np.array(1)
    with pytest.raises(UserError, match="is not the state of SNES after generation 2"):
        fresh.resume(history, {evosax_es.STATE_FILE: state}, "history.npz")
    other = optimisers.create(config("xNES", **{"popsize": 4}), 0)
    with pytest.raises(UserError, match="is not the state of xNES"):
        other.resume(history, {evosax_es.STATE_FILE: load_npz(out / "runs/run_000/optimiser.npz")}, "history.npz")


@pytest.mark.slow
@pytest.mark.registry
def test_every_supported_strategy_of_the_registry_runs_and_resumes(tmp_path):
    """One smoke test over the whole registry (evosax's own habit): every strategy runs
    two generations and resumes exactly from its saved state. About 2 min of JAX compiling, so it is
    run on demand (`pytest -m registry`), and on a new evosax version; the handful above run always."""
    failures = []
    for strategy in evosax_es.strategies():
        cfg = config(strategy)
        live = optimisers.create(cfg, 0)
        history = drive(live, 2)
        fresh = restored(cfg, history, live.state_files(history), tmp_path)
        if fresh.ask().tobytes() != live.ask().tobytes():
            failures.append(strategy)
    assert not failures


def test_a_changed_saved_state_is_refused_before_anything_runs(tmp_path, capsys):
    """Integrity of an optimiser's state: optimiser.npz is in the run's checksums; a changed one stops the resume, untouched."""
    cfg = config("SNES", **{"generations": 2, "duration": 2.0, "popsize": 4, "reps": 1})
    path = tmp_path / "c.toml"
    path.write_text(cfg.to_toml())
    out = tmp_path / "run"
    assert run_cli(capsys, "evolve", str(path), "--out", str(out), "--quiet")[0] == 0
    state = out / "runs/run_000/optimiser.npz"
    data = bytearray(state.read_bytes())
    data[-30] ^= 1
    state.write_bytes(bytes(data))
    code, _, err = run_cli(capsys, "evolve", str(path), "--out", str(out), "--quiet")
    assert code == 2 and "optimiser.npz' was changed after hetswarm wrote it" in err
    assert state.read_bytes() == bytes(data)


def test_a_strategy_that_diverges_stops_with_one_line():
    """A strategy whose state turns NaN asks non-finite genomes: one line, not a NaN episode."""
    opt = optimisers.create(config("SNES"), 0)
    opt.ask()
    opt.tell(np.zeros(8))
    opt.state = opt.state.replace(std=opt.state.std * np.inf)  # as an unstable learning rate would leave it
    with pytest.raises(UserError, match="SNES asked non-finite genomes in generation 1 .it diverged."):
        opt.ask()


def test_without_evosax_evolving_is_one_line_naming_the_extra_and_reading_is_not(tmp_path, monkeypatch, capsys):
    """evosax is an optional extra; without it a config of its kind loads (a finished run can be
    read, plotted and reported) and evolving it is one line naming the install command."""
    import sys

    monkeypatch.setitem(sys.modules, "evosax", None)  # `import evosax…` raises ImportError
    monkeypatch.setitem(sys.modules, "evosax.algorithms", None)
    cfg = config("SNES")
    assert cfg.optimiser.strategy == "SNES" and optimisers.label(cfg).startswith("SNES (evosax")
    path = tmp_path / "c.toml"
    path.write_text(cfg.to_toml())
    code, _, err = run_cli(capsys, "evolve", str(path), "--out", str(tmp_path / "out"), "--quiet")
    assert code == 2 and "needs the optional extra: pip install 'hetswarm[evosax]'" in err.strip().splitlines()[-1]
    assert not (tmp_path / "out").exists()
