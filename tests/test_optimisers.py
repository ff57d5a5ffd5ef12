"""The optimiser registry (docs/optimisers.md): every kind keeps the ask / tell contract, resumes exactly, and is named."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import run_cli
from hetswarm.config import load_config
from hetswarm.evolve import optimisers, run_experiment, rundir
from hetswarm.io import load_npz


def config_of(kind: str, **extra):
    return load_config("smoke", {"optimiser.kind": kind, "popsize": 6, "seed": 8, **extra})


def drive(opt, generations: int, rng):
    """Ask / tell with random fitness and descriptors in [0, 1]; the History of what was told."""
    genomes, fitness, descriptors = [], [], []
    for _ in range(generations):
        x = opt.ask()
        f = rng.uniform(0.1, 0.5, len(x))
        d = rng.uniform(0.0, 1.0, (len(x), len(opt.measures)))
        opt.tell(f, d if opt.measures else None)
        genomes.append(x), fitness.append(f), descriptors.append(d)
    fitness = np.array(fitness)
    return rundir.History(np.array(genomes), fitness[:, :, None], fitness, np.array(descriptors))


@pytest.mark.parametrize("kind", list(optimisers.KINDS))
def test_every_kind_asks_within_the_bounds_and_resumes_to_the_same_next_ask(kind, tmp_path):
    """λ genomes of length L within the bounds; the files a kind writes with a checkpoint
    (or none, for a kind that replays) bring a fresh optimiser to exactly where the live one is."""
    config = config_of(kind)
    live = optimisers.create(config, 0)
    history = drive(live, 3, np.random.default_rng(0))
    assert history.genomes.shape == (3, 6, config.genome_length)
    low, high = config.optimiser.bounds
    assert np.all((history.genomes >= low) & (history.genomes <= high))
    saved = {}
    for name, data in live.state_files(history).items():
        (tmp_path / name).write_bytes(data)
        saved[name] = load_npz(tmp_path / name)
    fresh = optimisers.create(config, 0)
    fresh.resume(history, saved, "history.npz")
    assert fresh.ask().tobytes() == live.ask().tobytes()


@pytest.mark.parametrize("kind", list(optimisers.KINDS))
def test_every_kind_has_a_label_and_its_defaults_are_a_valid_config(kind):
    """The report and the log name the optimiser; a kind's defaults alone make a valid config."""
    config = config_of(kind)
    assert config.optimiser.kind == kind and isinstance(optimisers.label(config), str)
    optimisers.check(config)
    assert load_config(_toml(config)).optimiser == config.optimiser  # config.toml reads back as it was


def _toml(config):
    import tempfile
    from pathlib import Path

    path = Path(tempfile.mkdtemp()) / "c.toml"
    path.write_text(config.to_toml())
    return path


def test_cma_is_the_default_and_a_config_without_a_kind_is_cma():
    """`[optimiser] kind = "cma"` is the default; the presets leave it out."""
    assert load_config("paper").optimiser.kind == "cma"
    assert load_config("paper").optimiser.sigma0 == 1.0


def test_the_optimiser_option_sets_the_kind_and_the_report_names_it(tmp_path, capsys):
    """`hetswarm evolve --optimiser KIND`; the report's configuration names the optimiser."""
    from hetswarm.evolve.directory import RunDirectory
    from hetswarm.experiments.validation_dir import ValidatedRun, ValidationDirectory
    from hetswarm.report.report import _configuration

    out = tmp_path / "run"
    code, _, err = run_cli(
        capsys, "evolve", "smoke", "--optimiser", "evosax", "--generations", "2", "--duration", "2",
        "--popsize", "4", "--reps", "1", "--out", str(out), "--quiet",
    )  # fmt: skip
    assert code == 0, err
    assert rundir.saved_config(out).optimiser.kind == "evosax"
    assert '- Optimiser: SNES (evosax 0.3.2, σ0 1) (`[optimiser] kind = "evosax"`' in _configuration(
        ValidatedRun(out, ValidationDirectory(out / "v", {}), RunDirectory.open(out))  # a validation not run yet
    )
    code, _, err = run_cli(capsys, "evolve", "smoke", "--optimiser", "nope", "--out", str(tmp_path / "x"))
    assert code == 2 and "unknown optimiser kind 'nope'; valid: cma, evosax" in err and not (tmp_path / "x").exists()


def test_a_cma_run_resumes_by_replay_and_writes_no_state_file(tmp_path):
    """§7: the paper's optimiser resumes by replaying its record; its run folder holds no optimiser.npz."""
    config = config_of("cma", generations=2, duration=2.0, reps=1)
    run_experiment(config, tmp_path / "r", quiet=True)
    assert not (rundir.run_path(tmp_path / "r", 0) / rundir.OPTIMISER_STATE).exists()
