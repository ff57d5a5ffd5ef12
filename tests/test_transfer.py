"""`validate --only transfer` (docs/physics.md): both engines on the same spawns, the gap per finding, resume."""

from __future__ import annotations

import math

import numpy as np
import pytest

import hetswarm as h
from hetswarm.cli import main
from hetswarm.controller import SavedController
from hetswarm.errors import UserError
from hetswarm.experiments import transfer
from hetswarm.experiments.registry import EXPERIMENTS
from hetswarm.experiments.tidy import read_rows
from hetswarm.experiments.validate import run_validation
from hetswarm.model.regulator import regulator_preset
from hetswarm.seeds import generator

pytest.importorskip("mujoco")

TASK = {"arena": "circle", "n_robots": 6, "counts": [3, 3], "r_dist": 0.1, "duration": 1.0}


def controller() -> SavedController:
    res = h.draw_reservoirs(generator(1), 2)
    genome = generator(2).uniform(-1, 1, res.genome_length)
    return SavedController(genome, res, fitness=0.3, run=0, generation=2, candidate=1, task=h.Task.from_dict(TASK))


def test_transfer_conditions_pair_every_variant_under_both_engines():
    """One configuration for all: fixed and adaptive, kinematic and mujoco, share their spawns (§9)."""
    conds = EXPERIMENTS["transfer"].conditions(h.Task(), {"paper": regulator_preset("paper")})
    assert {c.engine for c in conds} == {"kernel", "mujoco"} and {c.config for c in conds} == {0}
    assert len({c.name for c in conds}) == len(conds) == 4
    assert [c.name for c in conds if c.engine == "kernel"] == [
        c.name.removesuffix("|mujoco") for c in conds if c.engine == "mujoco"
    ]


def test_transfer_runs_both_engines_and_resumes(tmp_path):
    """The rows say which engine ran; the same spawns give the same first light; a second run skips all."""
    out = tmp_path / "validation"
    lines = []
    run_validation(controller(), out, reps=2, seed=3, only="transfer", regulator="paper", workers=1, echo=lines.append)
    rows = read_rows(out / "transfer" / "episodes.csv")
    assert sorted({r["engine"] for r in rows}) == ["kinematic", "mujoco"] and len(rows) == 8
    assert {r["episode_seed"] for r in rows if r["engine"] == "mujoco"} == {
        r["episode_seed"] for r in rows if r["engine"] == "kinematic"
    }
    summary = (out / "transfer" / "summary.md").read_text()
    assert "mujoco − kinematic" in summary and "Group roles" in summary and "Adaptive − fixed" in summary
    again = []
    run_validation(controller(), out, reps=2, seed=3, only="transfer", regulator="paper", workers=1, echo=again.append)
    assert sum("done earlier, skipped" in line for line in again) == 4
    # the rest of this directory was (would be) made by the kinematic engine: another engine is refused
    with pytest.raises(UserError, match="engine differ"):
        run_validation(controller(), out, reps=2, seed=3, only="transfer", regulator="paper", engine="mujoco")


def test_paired_gap_is_the_mean_twin_difference():
    k = np.array([0.30, 0.40, 0.50, 0.20])
    m = k + np.array([0.01, 0.03, 0.02, 0.02])
    g = transfer.paired_gap(k, m)
    assert math.isclose(g["gap"], 0.02) and g["low"] < 0.02 < g["high"] and g["p"] < 0.05 and g["n"] == 4


def test_summary_reports_roles_and_the_adaptive_effect():
    """Group roles and the adaptive − fixed effect per engine, from tidy rows (no simulation)."""
    rows = []
    for engine, shift in (("kinematic", 0.0), ("mujoco", -0.02)):
        for rep in range(5):
            for controller_, counts, base in (("fixed", "10:10", 0.30), ("adaptive", "adaptive", 0.36)):
                f = base + shift + 0.01 * rep
                rows.append(
                    {
                        "counts": counts,
                        "controller": controller_,
                        "regulator": "paper" if controller_ == "adaptive" else "",
                        "period": 5.0 if controller_ == "adaptive" else math.nan,
                        "engine": engine,
                        "repetition": rep,
                        "fitness": f,
                        "fitness_g0": f + 0.05,
                        "fitness_g1": f - 0.05,
                        "order": 0.4 + shift,
                        "order_g0": 0.3 + 0.001 * rep,
                        "order_g1": 0.5 - 0.002 * rep,
                    }
                )
    s = transfer.summary(rows)
    assert math.isclose(s.facts["variants"]["10:10"]["fitness"]["gap"], -0.02)
    roles = s.facts["roles"]["10:10"]
    assert roles["verdict"] == {"fitness": "holds", "order": "holds"}
    assert roles["mujoco"]["fitness_lead"]["group"] == "group 0" and roles["mujoco"]["order_lead"]["group"] == "group 1"
    effect = s.facts["effect"]["adaptive (paper, 5 s)"]
    assert effect["survives"] and all(effect[e]["p"] < 0.05 for e in ("kinematic", "mujoco"))


@pytest.mark.parametrize(
    "argv, words",
    [
        (["simulate", "--engine", "isaac"], "unknown engine 'isaac'; valid: kinematic, mujoco"),
        (["simulate", "--workers", "2"], "--workers sets the mujoco engine's processes"),
        (["simulate", "--engine", "mujoco", "--workers", "0"], "--workers"),
    ],
)
def test_bad_engine_options_are_one_line(capsys, argv, words):
    with pytest.raises(SystemExit) as stop:
        main(argv)
    assert stop.value.code == 2
    err = capsys.readouterr().err
    assert words in err and "Traceback" not in err
