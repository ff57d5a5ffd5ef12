"""`hetswarm bench --scaling` (docs/performance.md): the cost per robot-control-period against N and threads,
its table and files, and its refusals. Tiny runs only; no timing is asserted."""

from __future__ import annotations

import csv
import io
import json
import signal

import numba
import pytest

from conftest import run_cli
from hetswarm.interrupt import Interrupted
from hetswarm.sim import bench
from hetswarm.sim.bench import SCALING_COLUMNS, run_scaling

TINY = ["--min-seconds", "0.01", "--duration", "1", "--repeats", "1"]


def test_a_tiny_scaling_run_prints_its_points_and_writes_json_csv_and_png(capsys, tmp_path):
    """Every (N, threads) point has its episodes, rates and ratio; the three files parse."""
    before = numba.get_num_threads()
    out = tmp_path / "o"
    code, stdout, err = run_cli(
        capsys, "bench", "--scaling", "--sizes", "10,20,30", "--threads-list", "1", *TINY, "--out", str(out), "--json"
    )
    assert code == 0, err
    assert numba.get_num_threads() == before
    report = json.loads(stdout)
    assert report == json.loads((out / "scaling.json").read_text())
    assert report["duration"] == 1.0 and report["steps"] == 10 and report["duration_rule"] == "given"
    points = report["points"]
    assert [(p["robots"], p["threads"]) for p in points] == [(10, 1), (20, 1), (30, 1)]
    for p in points:
        assert set(SCALING_COLUMNS) <= set(p)
        assert p["episodes"] >= 1 and p["robot_control_periods"] == p["episodes"] * p["robots"] * 10
        assert p["ns_per_rcp"] > 0 and p["rcp_per_second"] > 0 and len(p["kernel_times"]) == 1
    by_n = {p["robots"]: p for p in points}
    assert by_n[20]["relative_to_20"] == 1.0
    assert by_n[30]["spawn_density"] == pytest.approx(by_n[20]["spawn_density"])  # §2: the same density
    rows = list(csv.DictReader(io.StringIO((out / "scaling.csv").read_text())))
    assert list(rows[0]) == list(SCALING_COLUMNS) and [int(r["robots"]) for r in rows] == [10, 20, 30]
    assert float(rows[1]["relative_to_20"]) == 1.0 and rows[0]["target"] == ""
    png = (out / "scaling.png").read_bytes()
    assert png.startswith(b"\x89PNG\r\n\x1a\n")
    import matplotlib.pyplot as plt

    assert plt.imread(io.BytesIO(png)).ndim == 3
    assert "N = 10, 1 thread" in err  # one progress line per point, on stderr


def test_the_table_names_its_columns_and_where_the_files_went(capsys, tmp_path):
    code, stdout, err = run_cli(
        capsys, "bench", "--scaling", "--sizes", "20", "--threads", "1", *TINY, "--out", str(tmp_path)
    )
    assert code == 0, err
    for column in ("N", "threads", "episodes", "Mrcp/s", "ns/rcp", "× N = 20"):
        assert column in stdout
    assert "written to" in stdout and sorted(p.name for p in tmp_path.iterdir()) == sorted(
        ["scaling.json", "scaling.csv", "scaling.png"]
    )


def test_run_scaling_keeps_episodes_a_multiple_of_the_threads_and_restores_them():
    """Both threads have work; without N = 20 there is no ratio; numba's thread count comes back."""
    most = numba.config.NUMBA_NUM_THREADS
    threads = tuple(sorted({1, most}))
    numba.set_num_threads(1)
    try:
        report = run_scaling(sizes=(10, 30), threads=threads, min_seconds=0.01, duration=0.5, repeats=2)
        assert numba.get_num_threads() == 1
    finally:
        numba.set_num_threads(most)
    assert [(p["robots"], p["threads"]) for p in report["points"]] == [(n, t) for n in (10, 30) for t in threads]
    for p in report["points"]:
        assert p["episodes"] >= p["threads"] and p["episodes"] % p["threads"] == 0
        assert p["relative_to_20"] is None and len(p["kernel_times"]) == 2 and p["steps"] == 5


def test_an_automatic_duration_is_shared_by_every_point_within_10_to_600_s():
    report = run_scaling(sizes=(10, 20), threads=(1,), min_seconds=0.01, repeats=1)
    assert report["duration_rule"] == "automatic" and 10.0 <= report["duration"] <= 600.0
    assert {p["duration"] for p in report["points"]} == {report["duration"]}


def test_an_interrupt_restores_the_threads_and_writes_nothing(capsys, tmp_path, monkeypatch):
    """Ctrl-C during the timing: exit 130, one line, no file, numba's thread count as before."""
    before = numba.get_num_threads()
    calls = []
    timed = bench._timed

    def interrupted(*args):
        calls.append(1)
        if len(calls) == 3:
            raise Interrupted(signal.SIGINT)
        return timed(*args)

    monkeypatch.setattr(bench, "_timed", interrupted)
    code, stdout, err = run_cli(
        capsys, "bench", "--scaling", "--sizes", "10", "--threads-list", "1", *TINY, "--out", str(tmp_path / "o")
    )
    assert code == 130 and "interrupted by SIGINT" in err and "no partial file" in err
    assert not (tmp_path / "o").exists() and numba.get_num_threads() == before


@pytest.mark.parametrize(
    "argv, named",
    [
        (["--sizes", "10,x"], "--sizes"),
        (["--sizes", "10,10"], "more than once"),
        (["--sizes", "0,10"], "--sizes"),
        (["--sizes", "-5"], "--sizes"),
        (["--sizes", "2.5"], "--sizes"),
        (["--sizes", ""], "--sizes"),
        (["--sizes", "10001"], "--sizes"),
        (["--sizes", "9" * 400], "--sizes"),
        (["--min-seconds", "0"], "--min-seconds"),
        (["--min-seconds", "-1"], "--min-seconds"),
        (["--min-seconds", "nan"], "--min-seconds"),
        (["--min-seconds", "1e9"], "--min-seconds"),
        (["--min-seconds", "abc"], "--min-seconds"),
        (["--threads-list", "0"], "--threads-list"),
        (["--threads-list", "1,1"], "more than once"),
        (["--threads-list", str(numba.config.NUMBA_NUM_THREADS + 1)], "cores numba sees"),
        (["--threads", str(numba.config.NUMBA_NUM_THREADS + 1)], "cores numba sees"),
        (["--threads-list", "1", "--threads", "1"], "not both"),
        (["--duration", "0.15"], "control period"),
        (["--duration", "-1"], "--duration"),
        (["--reference-steps", "5"], "--reference-steps"),
        (["--repeats", "0"], "--repeats"),
    ],
)
def test_bad_scaling_input_is_one_line_exit_2_and_writes_nothing(capsys, tmp_path, argv, named):
    out = tmp_path / "o"
    code, stdout, err = run_cli(capsys, "bench", "--scaling", *argv, "--out", str(out))
    assert code == 2 and stdout == ""
    assert err.startswith("error: ") and err.count("\n") == 1 and named in err
    assert not out.exists()


@pytest.mark.parametrize("flag, value", [("--sizes", "10"), ("--min-seconds", "1"), ("--out", "o")])
def test_scaling_options_without_scaling_are_refused(capsys, tmp_path, flag, value):
    code, stdout, err = run_cli(capsys, "bench", flag, value)
    assert code == 2 and stdout == "" and err.count("\n") == 1 and "--scaling" in err


def test_an_out_that_is_a_file_is_refused_before_any_timing(capsys, tmp_path):
    (tmp_path / "f").write_text("")
    code, _, err = run_cli(capsys, "bench", "--scaling", "--sizes", "10", "--out", str(tmp_path / "f"))
    assert code == 2 and "is a file" in err and (tmp_path / "f").read_text() == ""
