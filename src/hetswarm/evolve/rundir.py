"""The run directory by path (SPEC §7): the names of earlier releases, each a line over the objects.

The layout, the checksums and every read and write of a run directory are hetswarm.evolve.directory's
(`RunDirectory`), hetswarm.evolve.run_folder's (`Run`) and hetswarm.evolve.history's (the record);
this module keeps the path-first names that the tests and benchmarks were written against. The
package itself takes the objects.
"""

from __future__ import annotations

from pathlib import Path

from hetswarm.config import ExperimentConfig
from hetswarm.evolve.directory import ROOT_FILES, RunDirectory, saved_config
from hetswarm.evolve.history import History, genotype_sd, load_history
from hetswarm.evolve.optimisers.qd_archive import ARCHIVE
from hetswarm.evolve.run_folder import HISTORY, OPTIMISER_STATE, RESERVOIRS, RUN_FILES, Run, run_networks, run_path
from hetswarm.model.controllers import Networks

__all__ = [
    "ARCHIVE",
    "HISTORY",
    "OPTIMISER_STATE",
    "RESERVOIRS",
    "ROOT_FILES",
    "RUN_FILES",
    "History",
    "checkpoint",
    "create_out_dir",
    "genotype_sd",
    "load_history",
    "lock",
    "open_run",
    "optimiser_files",
    "run_networks",
    "run_path",
    "saved_config",
    "start_run",
]


def checkpoint(run_dir: Path, config, networks: Networks, history: History, run: int, state=None) -> None:
    """Run.checkpoint of run `run`, whose folder is `run_dir`."""
    Run(RunDirectory(Path(run_dir).parent.parent, config), run).checkpoint(networks, history, state)


def open_run(out_dir: Path, config: ExperimentConfig, run: int) -> tuple[Networks, History]:
    """Run.resume: the run's networks and recorded history, checked against the config."""
    return Run(RunDirectory(out_dir, config), run).resume()


def optimiser_files(out_dir: Path, run: int) -> dict:
    """Run.optimiser_files (the config plays no part in them)."""
    return Run(RunDirectory(out_dir, None), run).optimiser_files()


def start_run(out_dir: Path, config: ExperimentConfig, run: int) -> Path:
    return Run(RunDirectory(out_dir, config), run).start()


def create_out_dir(out_dir: Path, config: ExperimentConfig) -> None:
    RunDirectory(out_dir, config).create()


def lock(out_dir: Path):
    return RunDirectory(out_dir, None).lock()
