"""One run of a run directory, DIR/runs/run_R (SPEC §7): its files read on first use, and its checkpoint.

The run folder's files are listed in hetswarm.evolve.directory's docstring (the whole layout, once);
their names are RUN_FILES here, and DIR/runs/run_R/checksums.json lists them (hetswarm.integrity),
so that concurrent runs never write the same manifest. history.npz is the one source of truth: the
other files derive from it and are rewritten with it at every checkpoint, two-phase with the
checksums, so after each generation (and after a crash anywhere) the folder is a valid checkpoint.
"""

from __future__ import annotations

from functools import cached_property
from pathlib import Path

import numpy as np

from hetswarm import integrity
from hetswarm.config import ExperimentConfig
from hetswarm.controller import SavedController, load_networks
from hetswarm.errors import UserError
from hetswarm.evolve.history import RESTART_HINT, History, controller_of, history_bytes, load_history, progress_table
from hetswarm.evolve.keys import RESERVOIR_KEY
from hetswarm.evolve.optimisers.qd_archive import ARCHIVE, Archive, read_archive
from hetswarm.io import ensure_dir, json_bytes, load_npz, npz_bytes, read_json
from hetswarm.model.controllers import Networks, draw_networks
from hetswarm.seeds import generator

RUNS, BEST = "runs", "best.json"
HISTORY, RESERVOIRS, PROGRESS, STATUS = "history.npz", "reservoirs.npz", "progress.csv", "status.json"
OPTIMISER_STATE = "optimiser.npz"  # written by the kinds that need them; ARCHIVE by quality-diversity kinds
RUN_FILES = (RESERVOIRS, HISTORY, PROGRESS, BEST, STATUS, OPTIMISER_STATE, ARCHIVE)  # in run_R/checksums.json


def run_path(out_dir: Path, run: int) -> Path:
    return Path(out_dir) / RUNS / f"run_{run:03d}"


def read_status(path: Path) -> dict | None:
    """status.json, or None if there is none; one line if it is not the count hetswarm writes."""
    if not path.exists():
        return None
    status = read_json(path)
    if not isinstance(status, dict) or not isinstance(status.get("generations_done"), int):
        raise UserError(f"{str(path)!r} is corrupted: no 'generations_done' count; {RESTART_HINT}")
    return status


def run_networks(config: ExperimentConfig, run: int) -> Networks:
    """The run's networks, their fixed arrays drawn from the run's seed (§5, §9)."""
    ctrl = config.controller
    return draw_networks(config.controller_kind, generator(config.seed, run, RESERVOIR_KEY), ctrl.n_groups, ctrl.hidden)


class Run:
    """One run of a run directory (hetswarm.evolve.directory.RunDirectory): each part is read on first
    use and kept; `resume` and `checkpoint` are the writer's, which reads afresh what it writes."""

    def __init__(self, directory, index: int):
        self.directory, self.index = directory, index
        self.path = run_path(directory.path, index)

    def __repr__(self) -> str:
        return f"Run({str(self.path)!r})"

    @property
    def config(self) -> ExperimentConfig:
        return self.directory.config

    # ---- reading: each part once ---------------------------------------------------------------
    @cached_property
    def status(self) -> dict | None:
        """status.json, or None before the run's first checkpoint."""
        return read_status(self.path / STATUS)

    @property
    def finished(self) -> bool:
        return bool(self.status and self.status.get("finished"))

    @cached_property
    def history(self) -> History:
        """history.npz checked against the config (empty before the first checkpoint)."""
        path = self.path / HISTORY
        return load_history(path, self.config) if path.is_file() else History.empty(self.config)

    @cached_property
    def networks(self) -> Networks:
        """The run's networks as reservoirs.npz holds them (drawn from the run's seed before its first checkpoint)."""
        path = self.path / RESERVOIRS
        if not path.is_file():
            return run_networks(self.config, self.index)
        ctrl = self.config.controller
        return load_networks(path, self.config.controller_kind, ctrl.n_groups, ctrl.hidden)

    @cached_property
    def best(self) -> SavedController:
        """The run's best controller so far (its best.json)."""
        return SavedController.load(self.path / BEST)

    @property
    def has_archive(self) -> bool:
        return (self.path / ARCHIVE).is_file()

    @cached_property
    def archive(self) -> Archive:
        """The run's quality-diversity archive, read with its history (no pyribs needed)."""
        where = f"run {self.index} of {str(self.directory.path)!r}"
        self.directory.require_archive()
        path = self.path / ARCHIVE
        if not self.history.generations or not path.is_file():
            raise UserError(f"{where} has no generation recorded yet: its archive is empty")
        arch = read_archive(load_npz(path), self.history, repr(str(path)), self.index)
        opt = self.config.optimiser
        if arch.descriptors != tuple(opt.descriptors) or arch.cells != tuple(opt.cells):
            raise UserError(f"{str(path)!r} is corrupted: its grid is not the config's ({', '.join(opt.descriptors)})")
        return arch

    # ---- writing: the evolution's resume and checkpoint --------------------------------------
    def resume(self) -> tuple[Networks, History]:
        """The run's networks and recorded history (empty for a new run), verified and checked against
        the config; one line naming the damage otherwise. Read afresh (the writer's view)."""
        networks, history = run_networks(self.config, self.index), History.empty(self.config)
        if not self.path.exists():
            return networks, history
        integrity.require_intact(self.path, RUN_FILES, top=self.directory.path)  # what is read is what hetswarm wrote
        res_file, hist_file = self.path / RESERVOIRS, self.path / HISTORY
        if res_file.exists():
            try:
                saved = load_networks(res_file, networks.kind, networks.n_groups, networks.hidden)
            except UserError as exc:
                raise UserError(f"{exc}; {RESTART_HINT}") from None
            if any(saved.fixed[name].tobytes() != value.tobytes() for name, value in networks.fixed.items()):
                raise UserError(
                    f"{str(res_file)!r} is not the networks of run {self.index} of this config; {RESTART_HINT}"
                )
        status = read_status(self.path / STATUS)
        if hist_file.exists():
            history = load_history(hist_file, self.config)
        done = status["generations_done"] if status else 0
        if done > history.generations:
            raise UserError(
                f"{str(hist_file)!r} holds {history.generations} generations but status.json records {done}: "
                f"the history is truncated; {RESTART_HINT}"
            )
        return networks, history

    def optimiser_files(self) -> dict[str, dict[str, np.ndarray]]:
        """The optimiser's saved files (name → arrays), as the last checkpoint wrote them."""
        return {name: load_npz(self.path / name) for name in (OPTIMISER_STATE, ARCHIVE) if (self.path / name).is_file()}

    def start(self) -> Path:
        """The run's folder, made if new, with the temp files of a killed process swept (never the real files)."""
        ensure_dir(self.path)
        integrity.sweep_temp(self.path)
        return self.path  # the networks are written with the first checkpoint (nothing before work is done)

    def checkpoint(self, networks: Networks, history: History, state: dict[str, bytes] | None = None) -> None:
        """Write the history first (the truth), then what derives from it; the run's manifest with them.

        `state`: the optimiser's own files (Optimiser.state_files), written in the same two-phase step.
        The directory's first checkpoint also writes DIR/config.toml, and a run's first its networks' fixed arrays.
        """
        config = self.config
        self.directory.note_session()
        items = {}
        if not (self.path / RESERVOIRS).exists():
            items[RESERVOIRS] = npz_bytes(**networks.fixed)  # as controller.save_networks writes them
        items[HISTORY] = history_bytes(history)
        items.update(state or {})
        items[PROGRESS] = progress_table(history, config.controller.n_groups).encode("utf-8")
        if history.generations:
            items[BEST] = json_bytes(controller_of(config, networks, history, self.index).to_json())
        done, total = history.generations, config.optimiser.generations
        items[STATUS] = json_bytes({"generations_done": done, "generations": total, "finished": done == total})
        integrity.write_files(self.path, items)
