"""Integrity of run and validation directories (docs/reliability.md): checksums, `hetswarm check`, refusals, no poisoning."""

from __future__ import annotations

import json
import re
import shutil
import time
from pathlib import Path

import numpy as np
import pytest

from conftest import OUT, made_directory, run_cli
from hetswarm import integrity
from hetswarm.errors import UserError
from hetswarm.evolve import run_experiment, rundir
from hetswarm.evolve.evaluate import LocalEvaluator
from hetswarm.experiments.tidy import COLUMNS, read_rows, rows_text
from hetswarm.io import save_npz, write_bytes

EVOLVE = ("evolve", "smoke", "--duration", "5", "--generations", "2", "-q")
VALIDATE = ("--reps", "2", "--duration", "2", "-q")

RUN_FILES = [
    "config.toml",
    "best.json",
    "runs/run_000/history.npz",
    "runs/run_000/best.json",
    "runs/run_000/progress.csv",
]
VALIDATION_FILES = ["validation/ratios/episodes.csv", "validation/regulator/regulator.toml", "validation/manifest.json"]


def cli(capsys, *args):
    return run_cli(capsys, *[str(a) for a in args])


def state(folder: Path) -> dict[str, tuple[bytes, int]]:
    """Every file under `folder` with its bytes and mtime: to show that nothing was rewritten. The
    `.lock` files are left out: a writer notes its pid there before it verifies (hetswarm.locks)."""
    return {
        p.relative_to(folder).as_posix(): (p.read_bytes(), p.stat().st_mtime_ns)
        for p in sorted(folder.rglob("*"))
        if p.is_file() and p.name != ".lock"
    }


@pytest.fixture(scope="module")
def made(tmp_path_factory):
    """A smoke run directory (1 run, 2 generations) with a small validation and a report."""
    # capsys is function-scoped: the CLI runs without it here
    return made_directory(
        tmp_path_factory, "made", [*EVOLVE, "--out", OUT], ["validate", OUT, *VALIDATE], ["report", OUT]
    )


@pytest.fixture
def copy(made, tmp_path) -> Path:
    target = tmp_path / "r"
    shutil.copytree(made, target, copy_function=shutil.copy2)
    return target


def change_byte(path: Path) -> None:
    data = bytearray(path.read_bytes())
    data[len(data) // 2] ^= 0x01
    path.write_bytes(bytes(data))


def truncate(path: Path) -> None:
    path.write_bytes(path.read_bytes()[: len(path.read_bytes()) // 3])


DAMAGES = {
    "changed": (change_byte, "was changed after hetswarm wrote it"),
    "truncated": (truncate, "is shorter than hetswarm wrote it"),
    "removed": (Path.unlink, "is missing"),
}


# --- a fresh directory ----------------------------------------------------------------------


def test_a_fresh_run_and_validation_directory_check_clean(made, capsys):
    """Every directory hetswarm writes has a checksum list; `hetswarm check` finds it intact."""
    code, out, err = cli(capsys, "check", made)
    assert code == 0 and "intact" in out and err == ""
    assert cli(capsys, "check", made / "validation")[0] == 0  # a validation directory on its own
    for root in (made, made / "runs" / "run_000", made / "validation"):
        assert (root / integrity.FILE).is_file() and integrity.verify(root) == []
    listed = integrity.listed(made / "validation")
    assert {
        "manifest.json",
        "ratios/episodes.csv",
        "regulator/regulator.toml",
        "retest/trace.npz",
        "timings.json",
        "figures/ratios.png",
    } <= set(listed)
    # a CMA-ES run writes no optimiser state (it resumes by replay) and no archive
    assert set(integrity.listed(made / "runs" / "run_000")) == set(rundir.RUN_FILES) - {
        rundir.OPTIMISER_STATE,
        rundir.ARCHIVE,
    }
    assert set(integrity.listed(made)) == {"config.toml", "best.json", "machine.json"}
    data = json.loads((made / integrity.FILE).read_text())
    assert data["format"] == "hetswarm-checksums" and data["version"] == 1
    assert all(set(e) == {"size", "sha256"} for e in data["files"].values())  # nothing left pending


# --- damage is named by check, evolve, validate and report; nothing is rewritten ------------


@pytest.mark.parametrize("damage", DAMAGES)
@pytest.mark.parametrize("rel", RUN_FILES + VALIDATION_FILES)
def test_damage_is_named_and_nothing_is_rewritten(copy, capsys, rel, damage):
    """A changed, truncated or removed file is named by `check`, by an evolve resume (run
    files), by `validate` and by `report`; each exits 2 with one line and rewrites nothing."""
    act, words = DAMAGES[damage]
    act(copy / rel)
    before = state(copy)
    commands = [("check", copy), ("validate", copy, *VALIDATE), ("report", copy)]
    if not rel.startswith("validation/"):
        commands.append((*EVOLVE, "--out", copy))
    for argv in commands:
        code, out, err = cli(capsys, *argv)
        assert code == 2, (argv, err)
        assert err.startswith("error: ") and err.count("\n") == 1, err
        text = out + err
        assert str(copy / rel) in text and words in text, (argv, text)
        assert state(copy) == before, argv


def test_check_lists_every_problem_and_commands_count_them(copy, capsys):
    change_byte(copy / "runs/run_000/history.npz")
    truncate(copy / "validation/ratios/episodes.csv")
    (copy / "config.toml").unlink()
    code, out, err = cli(capsys, "check", copy)
    problems = [line for line in out.splitlines() if " was made on " not in line]  # less where each was made
    assert code == 2 and len(problems) == 3 and "3 problems" in err
    code, _, err = cli(capsys, "report", copy)
    assert code == 2 and "config.toml' is missing (and 2 more problems)" in err and "hetswarm check" in err


def test_an_edited_best_json_is_not_silently_rewritten_by_evolve(copy, capsys):
    """Tester's case: `evolve` rewrote an edited best.json; now it refuses and leaves it as it is."""
    best = json.loads((copy / "best.json").read_text())
    best["fitness"] = 0.99
    (copy / "best.json").write_text(json.dumps(best, indent=2) + "\n")
    edited = (copy / "best.json").read_bytes()
    code, _, err = cli(capsys, *EVOLVE, "--out", copy)
    assert code == 2 and re.search(r"best\.json' (was changed|is shorter)", err)
    assert (copy / "best.json").read_bytes() == edited


def test_an_edited_config_is_refused_by_report(copy, capsys):
    """Tester's case: config.toml edited (generations 2 → 5) was reported as if true."""
    cfg = copy / "config.toml"
    cfg.write_text(cfg.read_text().replace("generations = 2", "generations = 5"))
    code, _, err = cli(capsys, "report", copy)
    assert code == 2 and re.search(r"config\.toml' (was changed|is shorter)", err)


def test_an_edited_fitness_in_episodes_csv_is_refused_by_report(copy, capsys):
    """Tester's case: an edited fitness in ratios/episodes.csv became the row's bold 'best'."""
    path = copy / "validation/ratios/episodes.csv"
    rows = read_rows(path)
    rows[0]["fitness"] = 0.99
    path.write_text(rows_text(rows))
    code, _, err = cli(capsys, "report", copy)
    assert code == 2 and re.search(r"episodes\.csv' (was changed|is shorter)", err)


# --- what is damaged anyway (accepted, or an older directory) is one line -------------------


def _set_cell(path: Path, column: str, value: str, line: int = 1) -> None:
    lines = path.read_text().splitlines()
    cells = lines[line].split(",")
    cells[COLUMNS.index(column)] = value
    lines[line] = ",".join(cells)
    path.write_text("\n".join(lines) + "\n")


def test_a_nan_fitness_accepted_by_the_user_is_still_refused_by_report(copy, capsys):
    """§6: fitness is always defined; a NaN is never dropped from a mean, even after `check --accept`."""
    _set_cell(copy / "validation/ratios/episodes.csv", "fitness", "nan")
    assert cli(capsys, "check", copy, "--accept")[0] == 0
    code, _, err = cli(capsys, "report", copy)
    assert code == 2 and "episodes.csv' line 2: column 'fitness' is NaN" in err and err.count("\n") == 1


@pytest.mark.parametrize(
    "rel, data, words",
    [
        ("config.toml", bytes(range(256)) * 4, "config.toml"),
        (
            "runs/run_000/progress.csv",
            b"generation,best,mean,sd,best_so_far\n0,0.1,0.1,0.0,0.1\n1,0.2,x",
            "progress.csv",
        ),
        ("runs/run_000/progress.csv", b"\x00\x01\xff" * 40, "progress.csv"),
        ("validation/ratios/episodes.csv", b"\x89PNG\x00\xff\xfe" * 30, "episodes.csv"),
        ("validation/manifest.json", b"[1, 2]", "manifest.json"),
        ("validation/timings.json", b'{"ratios": "slow"}', "timings.json"),
    ],
)
def test_damaged_files_accepted_anyway_are_one_error_line_in_report(copy, capsys, rel, data, words):
    """Tester's case: a truncated or binary episodes.csv or a random-bytes config.toml ended in a traceback."""
    (copy / rel).write_bytes(data)
    assert cli(capsys, "check", copy, "--accept")[0] == 0
    code, _, err = cli(capsys, "report", copy)
    assert code == 2 and err.startswith("error: ") and err.count("\n") == 1 and words in err, err


@pytest.mark.parametrize(
    "text, words",
    [
        ("", "not a hetswarm episode table"),
        ("a,b\n1,2\n", "not a hetswarm episode table"),
        (None, "is truncated"),
        (b"\xff\xfe\x00abc", "not UTF-8"),
        (b"experiment\x00,condition\n", "binary"),
    ],
)
def test_read_rows_refuses_a_damaged_table_in_one_line(tmp_path, text, words):
    path = tmp_path / "episodes.csv"
    good = rows_text([_row()])
    if text is None:
        text = good[:-7]
    path.write_bytes(text.encode() if isinstance(text, str) else text)
    with pytest.raises(UserError, match=words):
        read_rows(path)


def _row(**over) -> dict:
    row = {
        "experiment": "ratios",
        "condition": "c",
        "arena": "circle",
        "n_robots": 20,
        "counts": "20:0",
        "r_dist": 0.0,
        "controller": "fixed",
        "regulator": "",
        "period": float("nan"),
        "duration": 2.0,
        "repetition": 0,
        "episode_seed": "1-2-3",
        "fitness_name": "light",
        "model": "paper",
        "engine": "kinematic",
        "fitness": 0.5,
        "fitness_g0": 0.5,
        "fitness_g1": float("nan"),
        "order": 0.3,
        "order_g0": 0.3,
        "order_g1": float("nan"),
    }
    row.update(over)
    return row


@pytest.mark.parametrize(
    "column, value, words",
    [
        ("fitness", "nan", "is NaN"),
        ("order", "nan", "is NaN"),
        ("fitness", "1.5", "outside \\[0, 1\\]"),
        ("fitness_g0", "-0.1", "outside \\[0, 1\\]"),
        ("fitness", "abc", "not a number"),
        ("fitness", "", "is empty"),
        ("n_robots", "2.5", "not an integer"),
        ("duration", "inf", "infinite"),
    ],
)
def test_read_rows_refuses_bad_cells(tmp_path, column, value, words):
    """§6: fitness and order are in [0, 1] and always defined; group columns may be NaN (empty group)."""
    path = tmp_path / "episodes.csv"
    path.write_text(rows_text([_row(), _row(repetition=1)]))
    assert len(read_rows(path)) == 2  # NaN group columns and an empty regulator are fine
    _set_cell(path, column, value, line=2)
    with pytest.raises(UserError, match=f"line 3: .*{words}"):
        read_rows(path)


def test_a_row_with_a_missing_cell_is_refused(tmp_path):
    path = tmp_path / "episodes.csv"
    text = rows_text([_row()]).splitlines()
    path.write_text(text[0] + "\n" + text[1].rsplit(",", 1)[0] + "\n")
    with pytest.raises(UserError, match="line 2 has 20 cells, not 21"):
        read_rows(path)


# --- older directories: refused with a hint, accepted on request ----------------------------


def test_a_directory_without_checksums_is_refused_until_accepted(copy, capsys):
    """Without checksums.json nothing can be verified, so commands refuse and
    point at `hetswarm check DIR --accept`, which records the files as they are (user-driven)."""
    for root in (copy, copy / "runs/run_000", copy / "validation"):
        (root / integrity.FILE).unlink()
    code, out, err = cli(capsys, "check", copy)
    assert code == 2 and out.count("has no checksums.json") == 3
    for argv in (("report", copy), ("validate", copy, *VALIDATE), (*EVOLVE, "--out", copy)):
        code, _, err = cli(capsys, *argv)
        assert code == 2 and "--accept" in err, (argv, err)
    code, out, _ = cli(capsys, "check", copy, "--accept")
    assert code == 0 and out.count("recorded") == 3
    assert cli(capsys, "check", copy)[0] == 0
    assert cli(capsys, "report", copy)[0] == 0


def test_check_refuses_a_folder_that_is_not_hetswarms(tmp_path, capsys):
    (tmp_path / "notes.txt").write_text("mine")
    code, _, err = cli(capsys, "check", tmp_path)
    assert code == 2 and "not a hetswarm run or validation directory" in err


# --- crash safety ---------------------------------------------------------------------------


def test_a_kill_between_the_pending_and_the_final_manifest_write_is_not_damage(copy):
    """The two phases of an update, stopped after phase 1 or after the file write, verify clean."""
    run = copy / "runs/run_000"
    files = integrity.read_manifest(run)
    new = b"new history bytes"
    files["history.npz"]["pending"] = integrity.digest(new)
    integrity._save(run, files)  # phase 1 done; killed before the file is written
    assert integrity.verify(run) == []
    write_bytes(run / "history.npz", new)  # the file written; killed before phase 2
    assert integrity.verify(run) == []
    write_bytes(run / "history.npz", b"new history byteZ")
    assert "was changed" in integrity.verify(run)[0]


def test_a_kill_during_an_evolve_checkpoint_resumes_cleanly(copy, capsys):
    """The state a kill leaves mid-checkpoint (pending hashes, temp files) resumes without complaint."""
    run = copy / "runs/run_000"
    files = integrity.read_manifest(run)
    for rel in files:
        files[rel]["pending"] = integrity.digest(b"bytes that were never written")
    integrity._save(run, files)
    for folder in (copy, run, copy / "validation" / "ratios"):
        (folder / ".history.npz.abc123.tmp").write_bytes(b"half")
    (copy / "validation" / "retest" / ".retest.x1y2.mp4").write_bytes(b"half a video")
    assert cli(capsys, "check", copy)[0] == 0
    assert cli(capsys, *EVOLVE, "--generations", "3", "--out", copy)[0] == 2  # another config: still refused
    code, _, err = cli(capsys, *EVOLVE, "--out", copy)
    assert code == 0, err
    assert not list(copy.glob(".*.tmp")) and not list(run.glob(".*.tmp"))
    assert cli(capsys, "validate", copy, *VALIDATE)[0] == 0
    assert not list((copy / "validation").rglob(".*.tmp")) and not list((copy / "validation").rglob(".retest.*"))
    assert cli(capsys, "check", copy)[0] == 0


def test_a_write_by_other_code_that_was_cut_short_is_settled_by_the_next_run(tmp_path):
    """Figures, video and replay are hashed after they are written; a kill in between leaves
    'unknown', which verifies and is recorded by the next command that writes the directory."""
    with pytest.raises(KeyboardInterrupt):
        with integrity.writing(tmp_path, ["a.png"]):
            (tmp_path / "a.png").write_bytes(b"png")
            raise KeyboardInterrupt
    assert integrity.verify(tmp_path) == [] and integrity.read_manifest(tmp_path)["a.png"]["size"] == 3
    files = integrity.read_manifest(tmp_path)
    files["a.png"]["pending"] = integrity.UNKNOWN
    integrity._save(tmp_path, files)
    (tmp_path / "a.png").write_bytes(b"png2")
    assert integrity.verify(tmp_path) == []
    integrity.settle(tmp_path)
    assert integrity.read_manifest(tmp_path)["a.png"] == integrity.digest(b"png2")


# --- a failed command does not poison its directory -----------------------------------------


def test_reproduce_with_a_bad_seed_fails_at_once_and_creates_nothing(tmp_path, capsys):
    """`reproduce --seed -1` is refused before the evolution stage, in well under a second."""
    start = time.perf_counter()
    code, _, err = cli(capsys, "reproduce", "--scale", "smoke", "--out", tmp_path / "r", "--seed", "-1")
    assert code == 2 and "--seed must be a non-negative integer" in err
    assert time.perf_counter() - start < 1.0 and not (tmp_path / "r").exists()


class FailingEvaluator(LocalEvaluator):
    def evaluate(self, *args):
        raise UserError("the evaluation failed")


def test_an_evolve_that_fails_before_its_first_generation_does_not_block_another_config(tmp_path, capsys):
    """Nothing is written before the first generation, so a corrected command is not refused
    as 'made with another config'."""
    from hetswarm.config import load_config

    out = tmp_path / "r"
    with pytest.raises(UserError, match="the evaluation failed"):
        run_experiment(
            load_config("smoke", {"duration": 5.0, "generations": 2, "seed": 1}),
            out,
            quiet=True,
            evaluator=FailingEvaluator(),
        )
    assert not [p for p in out.rglob("*") if p.is_file() and p.name != ".lock"]
    code, _, err = cli(capsys, *EVOLVE, "--out", out)
    assert code == 0, err
    assert "seed = 2024" in (out / "config.toml").read_text()
    assert cli(capsys, "check", out)[0] == 0


def test_a_validate_that_fails_before_any_result_does_not_block_other_settings(made, tmp_path, capsys, monkeypatch):
    """A validation directory with settings but no result yet takes the corrected settings."""
    import hetswarm.sim.batch as batch

    def boom(*args, **kwargs):
        raise UserError("the simulation failed")

    out = tmp_path / "v"
    code, _, err = cli(capsys, "validate", made, "--out", out, "--regulator", tmp_path / "missing.toml", *VALIDATE)
    assert code == 2 and not out.exists()  # a bad regulator file: refused before anything is written
    monkeypatch.setattr(batch, "run_batch", boom)
    code, _, err = cli(capsys, "validate", made, "--out", out, "--seed", "3", "--only", "ratios", *VALIDATE)
    assert code == 2 and "the simulation failed" in err
    monkeypatch.undo()
    code, _, err = cli(capsys, "validate", made, "--out", out, "--seed", "4", "--only", "ratios", *VALIDATE)
    assert code == 0, err
    assert json.loads((out / "manifest.json").read_text())["seed"] == 4
    code, _, err = cli(capsys, "validate", made, "--out", out, "--seed", "5", "--only", "ratios", *VALIDATE)
    assert code == 2 and "other settings (seed differ)" in err  # with results, other settings are refused


def test_manifests_keep_every_number_bit_identical(made, tmp_path, capsys):
    """§7: the files are the same bytes as hetswarm.io writes them; a rerun gives the same history."""
    out = tmp_path / "again"
    assert cli(capsys, *EVOLVE, "--out", out)[0] == 0
    for rel in ("runs/run_000/history.npz", "runs/run_000/progress.csv", "best.json", "runs/run_000/reservoirs.npz"):
        assert (out / rel).read_bytes() == (made / rel).read_bytes(), rel
    with np.load(out / "runs/run_000/history.npz", allow_pickle=False) as data:
        h = {k: data[k] for k in data.files}
    assert h["genomes"].shape[0] == 2
    save_npz(tmp_path / "h.npz", compressed=False, **h)  # how hetswarm.io wrote it before checksums
    assert (tmp_path / "h.npz").read_bytes() == (out / "runs/run_000/history.npz").read_bytes()


def test_a_config_written_before_any_run_recorded_a_generation_does_not_block_another(tmp_path, capsys):
    """A start killed inside its first checkpoint (config.toml written, no run file yet) does
    not make the directory 'made with another config'; once a run has recorded work, it does."""
    from hetswarm.config import load_config

    out = tmp_path / "r"
    (out / "runs" / "run_000").mkdir(parents=True)
    integrity.write_file(out, "config.toml", load_config("smoke", {"seed": 1}).to_toml().encode())
    code, _, err = cli(capsys, *EVOLVE, "--out", out)
    assert code == 0, err
    assert "seed = 2024" in (out / "config.toml").read_text() and cli(capsys, "check", out)[0] == 0
    code, _, err = cli(capsys, *EVOLVE, "--seed", "1", "--out", out)
    assert code == 2 and "made with another config" in err


@pytest.mark.slow
def test_sigkills_at_random_moments_of_checkpointing_never_look_like_damage(tmp_path):
    """Kill -9 an evolve whose generations are short (checkpoints dominate) at several
    moments; after each kill `hetswarm check` finds the directory intact, and the resumed run ends
    with the files of an uninterrupted one (§7)."""
    import signal
    import subprocess
    import sys

    from hetswarm.config import load_config

    settings = {"generations": 40, "duration": 2.0, "popsize": 6, "n_robots": 6, "counts": [3, 3], "seed": 3}
    config = load_config("smoke", settings)
    reference = tmp_path / "reference"
    run_experiment(config, reference, quiet=True)
    (tmp_path / "tiny.toml").write_text(config.to_toml())
    out = tmp_path / "killed"
    cmd = [sys.executable, "-m", "hetswarm", "evolve", str(tmp_path / "tiny.toml"), "--out", str(out), "-q"]
    rng = np.random.default_rng(0)
    kills = 0
    for _ in range(3):
        proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
        deadline = time.monotonic() + 60
        status = out / "runs/run_000/status.json"
        start_mtime = status.stat().st_mtime_ns if status.exists() else 0
        while (
            proc.poll() is None
            and time.monotonic() < deadline
            and (not status.exists() or status.stat().st_mtime_ns == start_mtime)
        ):
            time.sleep(0.001)  # until this process has written a checkpoint
        time.sleep(rng.uniform(0.0, 0.05))
        if proc.poll() is None:
            proc.send_signal(signal.SIGKILL)
            kills += 1
        proc.wait()
        assert proc.returncode in (0, -signal.SIGKILL), proc.stderr.read().decode()
        check = subprocess.run([sys.executable, "-m", "hetswarm", "check", str(out)], capture_output=True, text=True)
        assert check.returncode == 0, check.stdout + check.stderr
    assert kills >= 2
    assert subprocess.run(cmd, capture_output=True, text=True).returncode == 0
    for rel in ("runs/run_000/history.npz", "runs/run_000/best.json", "best.json", "config.toml"):
        assert (out / rel).read_bytes() == (reference / rel).read_bytes(), rel
