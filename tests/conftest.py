"""Shared fixtures: small tasks, seeded reservoirs and genomes."""

from pathlib import Path

import pytest
from hypothesis import settings

# benchmarks/mutation.py runs the suite once per mutant: no example database carried from one
# mutant to the next, and the same examples every time (a score that does not drift between runs)
settings.register_profile("mutation", database=None, derandomize=True, deadline=None)

import hetswarm as hs
from hetswarm.cli import main
from hetswarm.seeds import generator


@pytest.fixture
def reservoirs():
    return hs.draw_reservoirs(generator(7, 0), 2)


@pytest.fixture
def genome(reservoirs):
    return generator(7, 1).uniform(-1.0, 1.0, reservoirs.genome_length)


def random_genomes(reservoirs, n, seed=11):
    return generator(seed).uniform(-2.0, 2.0, (n, reservoirs.genome_length))


def run_cli(capsys, *argv):
    """Run the CLI in-process; return (exit code, stdout, stderr)."""
    try:
        main(list(argv))
        code = 0
    except SystemExit as exc:
        code = exc.code or 0
    out, err = capsys.readouterr()
    return code, out, err


def made_directory(tmp_path_factory, name: str, *argvs) -> Path:
    """A run directory made by running the CLI command lines `argvs` in order (each must exit 0); the
    module-scoped fixtures that share one evolution across a test file build theirs with it."""
    out = tmp_path_factory.mktemp(name) / "r"
    for argv in argvs:
        argv = [out if a is OUT else a for a in argv]
        try:
            main([str(a) for a in argv])
        except SystemExit as exc:
            assert not exc.code, argv
    return out


OUT = object()  # stands for the directory in `made_directory`'s command lines
