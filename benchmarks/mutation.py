"""Mutation testing of the model and the kernel with cosmic-ray (see benchmarks/mutation.md).

    python benchmarks/mutation.py                 # every target of [tool.cosmic-ray.hetswarm], 2 workers
    python benchmarks/mutation.py --only kernel   # targets whose path contains 'kernel'
    python benchmarks/mutation.py --report        # the score of the sessions so far, no run

cosmic-ray makes the mutants (its operators, minus those excluded in pyproject.toml) and applies each
one to the file on disk; this script runs them on `--jobs` private copies of src/ and tests/ (so the
working tree is never mutated and two cores work at once), each with its target's focused test subset,
and stores every result in a cosmic-ray session (.mutation/<target>.sqlite: `cr-report` reads it).
A run that is stopped resumes where it was; `--fresh` starts over. Mutants listed in
benchmarks/mutation_equivalent.toml are scored as equivalent, not as survivors.
"""

from __future__ import annotations

import argparse
import ast
import difflib
import os
import queue
import re
import shutil
import signal
import sqlite3
import subprocess
import sys
import threading
import time
import tomllib
from pathlib import Path

from cosmic_ray.commands import init as cr_init
from cosmic_ray.config import ConfigDict, serialize_config
from cosmic_ray.mutating import use_mutation
from cosmic_ray.plugins import get_operator
from cosmic_ray.work_db import WorkDB, use_db
from cosmic_ray.work_item import TestOutcome, WorkerOutcome, WorkResult

ROOT = Path(__file__).resolve().parents[1]
STATE = ROOT / ".mutation"
EQUIVALENT = ROOT / "benchmarks" / "mutation_equivalent.toml"
OUTPUT_TAIL = 3000  # characters of a test run's output kept in the session


def load_settings() -> dict:
    """[tool.cosmic-ray] of pyproject.toml: cosmic-ray's own keys plus this script's `hetswarm` table."""
    with open(ROOT / "pyproject.toml", "rb") as f:
        return tomllib.load(f)["tool"]["cosmic-ray"]


def targets(settings: dict, only: list[str]) -> list[tuple[str, str]]:
    """(module path, subset name) of every file to mutate, in the order of pyproject."""
    out = []
    for pattern, subset in settings["hetswarm"]["targets"].items():
        for path in sorted(ROOT.glob(pattern)):
            rel = path.relative_to(ROOT).as_posix()
            if path.name != "__init__.py" and (not only or any(o in rel for o in only)):
                out.append((rel, subset))
    return out


def test_command(settings: dict, subset: str) -> list[str]:
    tests = settings["hetswarm"]["subsets"][subset]
    return [sys.executable, "-m", "pytest", *settings["hetswarm"]["pytest-args"], *tests]


def session_name(module: str) -> str:
    return module.removeprefix("src/hetswarm/").removesuffix(".py").replace("/", ".")


def cosmic_ray_config(settings: dict, module: str, subset: str) -> ConfigDict:
    """The cosmic-ray config of one target: `cosmic-ray exec` and `cr-report` can use it as well."""
    cfg = {k: v for k, v in settings.items() if k != "hetswarm"}
    cfg["module-path"] = module
    # what the script's workers run, spelled out for `cosmic-ray exec` (which mutates the tree in place)
    cfg["test-command"] = "env NUMBA_DISABLE_JIT=1 PYTHONPATH=src " + " ".join(test_command(settings, subset))
    return ConfigDict(cfg)


def annotation_spans(source: str) -> list[tuple[tuple[int, int], tuple[int, int]]]:
    """(start, end) of every annotation, if the module never evaluates them (`from __future__ import annotations`)."""
    tree = ast.parse(source)
    lazy = any(
        isinstance(n, ast.ImportFrom) and n.module == "__future__" and any(a.name == "annotations" for a in n.names)
        for n in tree.body
    )
    if not lazy:
        return []
    spans = []
    for node in ast.walk(tree):
        notes = []
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            notes.append(node.returns)
            a = node.args
            notes += [x.annotation for x in (*a.posonlyargs, *a.args, *a.kwonlyargs, a.vararg, a.kwarg) if x]
        elif isinstance(node, ast.AnnAssign):
            notes.append(node.annotation)
        spans += [((n.lineno, n.col_offset), (n.end_lineno, n.end_col_offset)) for n in notes if n is not None]
    return spans


def skip_rules(settings: dict, db: WorkDB, module: str) -> int:
    """Mark as skipped the excluded operators and the mutants that are equivalent by construction:
    lines matching `skip-lines`, and annotations that Python never evaluates."""
    exclude = re.compile("|".join(f"(?:{e})$" for e in settings["filters"]["operators-filter"]["exclude-operators"]))
    source = (ROOT / module).read_text()
    lines = source.splitlines()
    notes = annotation_spans(source)
    skip_lines = [
        (re.compile(r["pattern"]), r["reason"])
        for r in settings["hetswarm"].get("skip-lines", ())
        if re.search(r["file"], module)
    ]
    skipped = 0
    for item in db.pending_work_items:
        m = item.mutations[0]
        why = "excluded operator" if exclude.match(m.operator_name) else None
        for pattern, reason in skip_lines:
            if why is None and pattern.search(lines[m.start_pos[0] - 1]):
                why = f"equivalent by construction: {reason}"
        # cosmic-ray counts columns from 0 like ast, lines from 1 like ast
        if why is None and any(start <= tuple(m.start_pos) and tuple(m.end_pos) <= end for start, end in notes):
            why = "equivalent by construction: an annotation (never evaluated: from __future__ import annotations)"
        if why:
            db.set_result(item.job_id, WorkResult(worker_outcome=WorkerOutcome.SKIPPED, output=why))
            skipped += 1
    return skipped


def prepare(settings: dict, module: str, subset: str, fresh: bool) -> Path:
    """Create (or reuse) the session of one target; returns the session's path."""
    STATE.mkdir(exist_ok=True)
    name = session_name(module)
    config = cosmic_ray_config(settings, module, subset)
    (STATE / f"{name}.toml").write_text(serialize_config(config))
    db_path = STATE / f"{name}.sqlite"
    if fresh and db_path.exists():
        db_path.unlink()
    if not db_path.exists():
        os.chdir(ROOT)  # cosmic-ray records the module path as given: relative to the repository
        with use_db(str(db_path), WorkDB.Mode.create) as db:
            cr_init([Path(module)], db, config.operators_config)
            skip_rules(settings, db, module)
    return db_path


def copy_tree(dest: Path) -> None:
    """A private copy of what the tests need: src/, tests/, pyproject.toml."""
    if dest.exists():
        shutil.rmtree(dest)
    dest.mkdir(parents=True)
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc", ".hypothesis")
    for part in ("src", "tests"):
        shutil.copytree(ROOT / part, dest / part, ignore=ignore)
    shutil.copy2(ROOT / "pyproject.toml", dest / "pyproject.toml")


def run_tests(command: list[str], cwd: Path, timeout: float, jit: bool = False) -> tuple[TestOutcome, str]:
    """Run a focused subset in `cwd`; the kernel runs as plain Python unless `jit`."""
    env = dict(os.environ, PYTHONPATH=str(cwd / "src"), PYTHONDONTWRITEBYTECODE="1", NUMBA_DISABLE_JIT="1")
    if jit:
        env.pop("NUMBA_DISABLE_JIT")
    proc = subprocess.Popen(
        command, cwd=cwd, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, start_new_session=True
    )
    try:
        out, _ = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.communicate()
        return TestOutcome.KILLED, "timeout"
    text = out.decode("utf-8", "replace")[-OUTPUT_TAIL:]
    return (TestOutcome.KILLED if proc.returncode else TestOutcome.SURVIVED), text


def mutate_and_test(item, workdir: Path, command: list[str], timeout: float, jit: bool = False) -> WorkResult:
    """cosmic-ray's mutate-and-test, in a private copy of the tree."""
    m = item.mutations[0]
    operator = get_operator(m.operator_name)(**(m.operator_args or {}))
    with use_mutation(workdir / m.module_path, operator, m.occurrence) as (before, after):
        if after is None:
            return WorkResult(worker_outcome=WorkerOutcome.NO_TEST)
        outcome, output = run_tests(command, workdir, timeout, jit)
    diff = "".join(
        difflib.unified_diff(
            before.splitlines(True), after.splitlines(True), f"a/{m.module_path}", f"b/{m.module_path}", n=1
        )
    )
    return WorkResult(worker_outcome=WorkerOutcome.NORMAL, test_outcome=outcome, output=output, diff=diff)


def baseline(settings: dict, jobs_by_target, workdir: Path) -> None:
    """Every focused subset must pass on the unmutated code, or no score means anything."""
    for subset in sorted({s for _, s in jobs_by_target}):
        start = time.monotonic()
        outcome, output = run_tests(test_command(settings, subset), workdir, 600)
        if outcome != TestOutcome.SURVIVED:
            sys.exit(f"baseline: the {subset!r} subset fails on unmutated code:\n{output}")
        print(f"baseline: {subset} subset passes in {time.monotonic() - start:.1f} s", flush=True)


def execute(settings: dict, sessions: list[tuple[str, str, Path]], n_jobs: int) -> None:
    timeout = float(settings["timeout"])
    work: queue.Queue = queue.Queue()
    for _module, subset, db_path in sessions:
        with use_db(str(db_path), WorkDB.Mode.open) as db:
            for item in db.pending_work_items:
                work.put((db_path, item, test_command(settings, subset)))
    total = work.qsize()
    print(f"{total} mutants to run on {n_jobs} workers", flush=True)
    if not total:
        return
    # private copies per run (two runs at once must never share one) removed at the end
    workdirs = [STATE / f"work-{os.getpid()}-{i}" for i in range(n_jobs)]
    for w in workdirs:
        copy_tree(w)
    try:
        _execute(settings, sessions, work, total, workdirs, timeout)
    finally:
        for w in workdirs:
            shutil.rmtree(w, ignore_errors=True)


def _execute(settings, sessions, work, total, workdirs, timeout) -> None:
    baseline(settings, [(m, s) for m, s, _ in sessions], workdirs[0])
    results: queue.Queue = queue.Queue()

    def worker(workdir: Path) -> None:
        while True:
            try:
                db_path, item, command = work.get_nowait()
            except queue.Empty:
                return
            results.put((db_path, item.job_id, mutate_and_test(item, workdir, command, timeout)))

    threads = [threading.Thread(target=worker, args=(w,), daemon=True) for w in workdirs]
    start = time.monotonic()
    for t in threads:
        t.start()
    dbs: dict[Path, WorkDB] = {}
    try:
        for done in range(1, total + 1):
            while True:  # a timeout keeps Ctrl-C answered; results in flight are simply run again next time
                try:
                    db_path, job_id, result = results.get(timeout=1.0)
                    break
                except queue.Empty:
                    continue
            if db_path not in dbs:
                dbs[db_path] = WorkDB(str(db_path), WorkDB.Mode.open)
            dbs[db_path].set_result(job_id, result)
            if done % 25 == 0 or done == total:
                spent = time.monotonic() - start
                print(
                    f"{done}/{total} mutants, {spent / 60:.1f} min, about {spent / done * (total - done) / 60:.1f} min left",
                    flush=True,
                )
    finally:
        for db in dbs.values():
            db.close()
    print(f"ran {total} mutants in {(time.monotonic() - start) / 60:.1f} min", flush=True)


def reopen_survivors(sessions: list[tuple[str, str, Path]]) -> None:
    """Forget the results of the survivors (not the equivalent ones), so that the run tries them again."""
    table = equivalent_mutants()
    for module, _, db_path in sessions:
        if not db_path.exists():
            continue
        with use_db(str(db_path), WorkDB.Mode.open) as db:
            again = [
                item.job_id
                for item, result in db.completed_work_items
                if result.test_outcome == TestOutcome.SURVIVED
                and result.worker_outcome == WorkerOutcome.NORMAL
                and not find_equivalent(module, item.mutations[0].operator_name, result.diff or "", table)
            ]
        with sqlite3.connect(db_path) as con:
            con.executemany("DELETE FROM work_results WHERE job_id = ?", [(j,) for j in again])
        print(f"{module}: {len(again)} survivors to run again", flush=True)


JIT_MARK = "[killed with numba's JIT on] "


def recheck_with_jit(settings: dict, sessions: list[tuple[str, str, Path]]) -> None:
    """Run the survivors again with numba compiling the kernel (≈ 10–30 s each): a mutant that only
    numba can tell apart (a typing error, a float division by zero that plain Python turns into NaN)
    is killed there."""
    table = equivalent_mutants()
    workdir = STATE / f"work-{os.getpid()}-jit"
    copy_tree(workdir)
    try:
        _recheck(settings, sessions, table, workdir)
    finally:
        shutil.rmtree(workdir, ignore_errors=True)


def _recheck(settings, sessions, table, workdir) -> None:
    for module, subset, db_path in sessions:
        with use_db(str(db_path), WorkDB.Mode.open) as db:
            for item, result in db.completed_work_items:
                m = item.mutations[0]
                if result.test_outcome != TestOutcome.SURVIVED or result.worker_outcome != WorkerOutcome.NORMAL:
                    continue
                if find_equivalent(module, m.operator_name, result.diff or "", table):
                    continue
                again = mutate_and_test(item, workdir, test_command(settings, subset), 600.0, jit=True)
                verdict = "killed" if again.test_outcome == TestOutcome.KILLED else "survives"
                print(f"JIT recheck {module}:{m.start_pos[0]} {m.operator_name}: {verdict}", flush=True)
                if again.test_outcome == TestOutcome.KILLED:
                    db.set_result(
                        item.job_id,
                        WorkResult(
                            worker_outcome=WorkerOutcome.NORMAL,
                            test_outcome=TestOutcome.KILLED,
                            diff=again.diff,
                            output=JIT_MARK + (again.output or ""),
                        ),
                    )


def equivalent_mutants() -> list[dict]:
    if not EQUIVALENT.exists():
        return []
    with open(EQUIVALENT, "rb") as f:
        return tomllib.load(f).get("equivalent", [])


def changed_lines(diff: str) -> tuple[str, str]:
    old = " ".join(
        line[1:].strip() for line in diff.splitlines() if line.startswith("-") and not line.startswith("---")
    )
    new = " ".join(
        line[1:].strip() for line in diff.splitlines() if line.startswith("+") and not line.startswith("+++")
    )
    return old, new


def find_equivalent(module: str, operator: str, diff: str, table: list[dict]) -> dict | None:
    old, new = changed_lines(diff)
    for entry in table:
        if (
            entry["file"] == module
            and entry["operator"] == operator
            and entry["before"] == old
            and entry["after"] == new
        ):
            return entry
    return None


def report(sessions: list[tuple[str, str, Path]]) -> None:
    """Per file: killed (of which by timeout), survived, equivalent, incompetent, skipped; then the survivors."""
    table = equivalent_mutants()
    rows, survivors, totals = [], [], [0] * 8
    for module, _, db_path in sessions:
        if not db_path.exists():
            continue
        killed = timeout = survived = equivalent = incompetent = skipped = pending = by_jit = 0
        with use_db(str(db_path), WorkDB.Mode.open) as db:
            pending = len(db.pending_work_items)
            for item, result in db.completed_work_items:
                m = item.mutations[0]
                if result.worker_outcome in (WorkerOutcome.SKIPPED, WorkerOutcome.NO_TEST):
                    skipped += result.worker_outcome == WorkerOutcome.SKIPPED and "equivalent" not in (
                        result.output or ""
                    )
                    equivalent += "equivalent" in (result.output or "")
                elif result.worker_outcome != WorkerOutcome.NORMAL or result.test_outcome == TestOutcome.INCOMPETENT:
                    incompetent += 1
                elif result.test_outcome == TestOutcome.SURVIVED:
                    entry = find_equivalent(module, m.operator_name, result.diff or "", table)
                    if entry:
                        equivalent += 1
                    else:
                        survived += 1
                        survivors.append((module, m.operator_name, m.start_pos[0], result.diff))
                else:
                    killed += 1
                    timeout += result.output == "timeout"
                    by_jit += (result.output or "").startswith(JIT_MARK)
        scored = killed + survived
        score = f"{100 * killed / scored:.1f} %" if scored else "–"
        rows.append((module, killed, timeout, by_jit, survived, equivalent, incompetent, pending, score))
        for i, v in enumerate((killed, timeout, by_jit, survived, equivalent, incompetent, pending)):
            totals[i] += v
        totals[7] += skipped
    print(
        "| file | killed | of which by timeout | of which only with JIT | survived | equivalent | incompetent | not run | score |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        print("| " + " | ".join(str(x) for x in r) + " |")
    k, s = totals[0], totals[3]
    if k + s:
        print(
            f"| **all** | {k} | {totals[1]} | {totals[2]} | {s} | {totals[4]} | {totals[5]} | {totals[6]} | "
            f"{100 * k / (k + s):.1f} % |"
        )
    print(
        f"\n(score = killed / (killed + survived), equivalent mutants excluded; "
        f"{totals[7]} mutants of excluded operators not counted)"
    )
    if survivors:
        print(f"\n## {len(survivors)} survivors\n")
        for module, op, line, diff in sorted(survivors):
            print(f"### {module}:{line} {op}\n```diff\n{diff}```\n")


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", action="append", default=[], help="run only targets whose path contains this")
    parser.add_argument("--jobs", type=int, default=2, help="parallel workers, each with its own copy (default 2)")
    parser.add_argument("--fresh", action="store_true", help="discard earlier results of the chosen targets")
    parser.add_argument("--report", action="store_true", help="only print the score of the sessions so far")
    parser.add_argument(
        "--survivors", action="store_true", help="run only the survivors of the earlier run again (after adding tests)"
    )
    parser.add_argument(
        "--jit-recheck", action="store_true", help="after the run, run the survivors again with numba's JIT on"
    )
    args = parser.parse_args(argv)
    # stop cleanly on SIGTERM and on SIGINT, also when started in the background (where SIGINT is ignored):
    # the private copies are removed, finished results are kept, a rerun resumes
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(143))
    signal.signal(signal.SIGINT, lambda *_: sys.exit(130))
    settings = load_settings()
    chosen = targets(settings, args.only)
    if not chosen:
        sys.exit(f"no target matches {args.only}")
    sessions = [(m, s, STATE / f"{session_name(m)}.sqlite") for m, s in chosen]
    if not args.report:
        sessions = [(m, s, prepare(settings, m, s, args.fresh)) for m, s in chosen]
        if args.survivors:
            reopen_survivors(sessions)
        execute(settings, sessions, max(1, args.jobs))
    if args.jit_recheck:
        recheck_with_jit(settings, sessions)
    report(sessions)


if __name__ == "__main__":
    main()
