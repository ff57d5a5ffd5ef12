"""What a validation directory is made with (SPEC §8, §9): its settings, checked before anything is written.

`check_settings` refuses a bad setting before the first write (`reproduce` calls it before its
evolution, `Validation` before its first result); `check_resumable` refuses a directory whose
results were made with other settings. MANIFEST is the file that records them
(hetswarm.experiments.validation_dir: the directory's layout).
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

from hetswarm import integrity, limits, locks, machine
from hetswarm.controller import SavedController
from hetswarm.errors import UserError
from hetswarm.experiments.registry import SWARM_SIZES, check_sizes
from hetswarm.experiments.regulator import resolve_regulator
from hetswarm.io import read_json, writable_dir
from hetswarm.model.fidelity import Model
from hetswarm.model.regulator import Regulator
from hetswarm.model.task import Task
from hetswarm.seeds import seed_sequence

MANIFEST, TIMINGS = "manifest.json", "timings.json"
SETTINGS = ("controller_sha256", "seed", "reps", "duration", "regulator", "model", "sizes", "engine")
# what a manifest written before a setting existed meant by leaving it out (sizes: §8.5's, as JSON has them)
OLD_DEFAULTS = {"model": "paper", "sizes": list(SWARM_SIZES), "engine": "kinematic"}
VALIDATION_ENGINES = ("kernel", "mujoco")  # run_batch's engines a validation runs under (docs/physics.md)
UNTRACKED_WORK = (MANIFEST, TIMINGS, machine.FILE, integrity.FILE)  # files that are not results


def validation_task(task: Task, model: str | None = None) -> Task:
    """The controller's training task under the validation's model: the one it was evolved under by
    default. Any aspect may change except the network, which gives the genome its meaning."""
    if model is None:
        return task
    new = Model.parse(model)
    if ("network" in new) != ("network" in task.fidelity):
        raise UserError(
            f"this controller was evolved with the {task.fidelity.follows('network')} network (model {task.model}); "
            f"model {new.name} has the {new.follows('network')} one, under which its genome means something else: "
            "keep the network aspect as it was"
        )
    return task.with_model(new)


def default_regulator(task: Task) -> str:
    """`--regulator` when none is given: the regulator derived from the ratio table (§8.3), or the
    released code's fixed one when the model's regulator aspect follows the released code."""
    return "released" if "regulator" in task.fidelity else "derived"


def check_settings(
    task: Task,
    out_dir,
    *,
    reps=60,
    seed=0,
    duration=None,
    regulator: str | None = None,
    model: str | None = None,
    sizes=None,
    engine: str = "kernel",
    workers: int | None = None,
):
    """Every validation setting checked, nothing written: (training, main label, main regulator).

    `reproduce` calls it before its evolution stage (a bad setting wastes no evolution), `Validation` before its first write.
    """
    limits.check_count("--reps", reps, 1, limits.MAX_REPS, "repetitions per condition")
    limits.check_count("--seed", seed, 0, limits.MAX_SEED)
    check_sizes(sizes)
    if engine not in VALIDATION_ENGINES:
        raise UserError(f"unknown engine {limits.shown(engine)}; valid: {', '.join(VALIDATION_ENGINES)}")
    if workers is not None:
        limits.check_count("--workers", workers, 1, 1024)
    if task.n_groups != 2:
        raise UserError(
            f"the validation experiments need a controller of 2 sub-groups; its task has counts {list(task.counts)}"
        )
    task = validation_task(task, model)
    # the training task with the validation's episode length: a bad duration fails here, before anything is written
    training = task if duration is None else task.replace(duration=duration)
    label, reg = resolve_regulator(regulator if regulator is not None else default_regulator(training))
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise UserError(f"output {str(out)!r} exists and is not a directory")
    writable_dir(out)
    return training, label, reg


def check_resumable(
    out_dir, training: Task, reps: int, seed: int, label: str, reg: Regulator | None, sizes=None
) -> None:
    """Refuse, before any work, a validation directory with results of other settings (the controller
    aside: `reproduce` checks this before its evolution has chosen one)."""
    out = Path(out_dir)
    if not (out / MANIFEST).is_file():
        return
    integrity.require_intact(out, (MANIFEST,))
    old = read_json(out / MANIFEST)
    mine = {
        "seed": int(seed),
        "reps": int(reps),
        "duration": training.duration,
        "regulator": {"label": label, **(reg_dict(reg) if reg else {})},
        "model": training.model,
        "sizes": list(check_sizes(sizes)),
    }
    diff = [k for k in mine if not isinstance(old, dict) or old.get(k, OLD_DEFAULTS.get(k)) != mine[k]]
    if diff and result_files(out):
        raise UserError(
            f"{str(out)!r} holds a validation with other settings ({', '.join(diff)} differ); "
            "give the same settings to resume it, or another --out"
        )


def result_files(out_dir) -> list[str]:
    """The result files of a validation directory (relative paths): what other settings must not be mixed with."""
    out = Path(out_dir)
    if not out.is_dir():
        return []
    return sorted(
        p.relative_to(out).as_posix()
        for p in out.rglob("*")
        if p.is_file()
        and p.relative_to(out).as_posix() not in UNTRACKED_WORK
        and p.name != locks.LOCK  # who is writing (hetswarm.locks), not a result
        and not p.relative_to(out).as_posix().startswith("selection/")  # its own settings (experiments.selection)
        and not (p.name.startswith(".") and p.name.endswith(".tmp"))
    )


def controller_digest(ctrl: SavedController) -> str:
    return hashlib.sha256(json.dumps(ctrl.to_json(), sort_keys=True).encode()).hexdigest()


def experiment_seeds(seed: int, exp_id: int, config: int, reps: int) -> list:
    """§9: episode seed = seed_sequence(S, experiment id, configuration index, repetition)."""
    return [seed_sequence(seed, exp_id, config, rep) for rep in range(reps)]


def reg_dict(reg: Regulator) -> dict:
    return {"thresholds": list(reg.thresholds), "p_green": list(reg.p_green), "period": reg.period}
