"""`hetswarm simulate` and the CLI's handling of bad input (docs/model.md, docs/reliability.md)."""

import json
import subprocess
import sys

import numpy as np
import pytest

from conftest import run_cli


def test_simulate_json_has_fitness_group_fitness_and_order(capsys):
    code, out, _ = run_cli(capsys, "simulate", "--duration", "3", "--reps", "3", "--groups", "8,12", "--json")
    assert code == 0
    data = json.loads(out)
    assert len(data["fitness"]) == 3 and len(data["order"]) == 3
    assert np.array(data["group_fitness"]).shape == (3, 2)


def test_simulate_prints_a_readable_summary(capsys):
    code, out, _ = run_cli(capsys, "simulate", "--duration", "2", "--robots", "6", "--arena", "banana")
    assert code == 0 and "fitness" in out and "group 1 (3 robots)" in out


def test_simulate_takes_a_genome_file_and_saves_a_trace(capsys, tmp_path):
    genome = np.linspace(-1, 1, 36)
    np.save(tmp_path / "g.npy", genome)
    (tmp_path / "g.json").write_text(json.dumps({"genome": genome.tolist()}))
    runs = []
    for name in ("g.npy", "g.json"):
        code, out, err = run_cli(
            capsys,
            "simulate",
            "--duration",
            "2",
            "--genome",
            str(tmp_path / name),
            "--json",
            "--trace",
            str(tmp_path / f"{name}.npz"),
        )
        assert code == 0, err
        runs.append(json.loads(out)["fitness"])
    assert runs[0] == runs[1]
    with np.load(tmp_path / "g.npy.npz", allow_pickle=False) as trace:
        assert trace["positions"].shape == (1, 21, 20, 2)


def test_simulate_is_reproducible_and_seeded(capsys):
    a = run_cli(capsys, "simulate", "--duration", "2", "--json", "--seed", "4")[1]
    b = run_cli(capsys, "simulate", "--duration", "2", "--json", "--seed", "4")[1]
    c = run_cli(capsys, "simulate", "--duration", "2", "--json", "--seed", "5")[1]
    assert json.loads(a)["fitness"] == json.loads(b)["fitness"] != json.loads(c)["fitness"]


@pytest.mark.parametrize(
    "args, message",
    [
        (["--arena", "moon"], "valid: circle"),
        (["--robots", "0"], "robots"),
        (["--groups", "25,-5"], "≥ 0"),
        (["--groups", "10,5"], "sum"),
        (["--groups", "a,b"], "comma-separated"),
        (["--r-dist", "-1"], "r_dist"),
        (["--duration", "0"], "duration"),
        (["--duration", "1.234"], "multiple"),
        (["--reps", "0"], "reps"),
        (["--genome", "/does/not/exist.npy"], "does not exist"),
        (["--genome", "genome.txt"], ".npy or .json"),
        (["--trace", "/proc/no-such/t.npz"], "cannot"),  # io makes missing folders; /proc refuses them
        (["--trace", "/proc/version/t.npz"], "is a file"),  # a file used as a folder
        (["--no-such-flag"], "No such option"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(capsys, args, message):
    code, out, err = run_cli(capsys, "simulate", "--duration", "1", *args)
    assert code == 2
    assert message in err and err.count("\n") == 1 and "Traceback" not in err


def test_genome_with_nan_or_wrong_length(capsys, tmp_path):
    np.save(tmp_path / "nan.npy", np.full(36, np.nan))
    np.save(tmp_path / "short.npy", np.zeros(10))
    assert "NaN" in run_cli(capsys, "simulate", "--duration", "1", "--genome", str(tmp_path / "nan.npy"))[2]
    code, _, err = run_cli(capsys, "simulate", "--duration", "1", "--genome", str(tmp_path / "short.npy"))
    assert code == 2 and "need 36" in err


def test_existing_trace_is_not_touched_on_bad_input(capsys, tmp_path):
    target = tmp_path / "keep.npz"
    target.write_bytes(b"precious")
    code, _, _ = run_cli(capsys, "simulate", "--duration", "1", "--groups", "3,3", "--trace", str(target))
    assert code == 2 and target.read_bytes() == b"precious"


def test_console_script_exits_2_without_traceback():
    proc = subprocess.run(
        [sys.executable, "-m", "hetswarm", "simulate", "--arena", "moon"], capture_output=True, text=True
    )
    assert proc.returncode == 2 and proc.stderr.startswith("error: unknown arena") and "Traceback" not in proc.stderr
