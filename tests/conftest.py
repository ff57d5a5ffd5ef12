"""Shared fixtures: small tasks, seeded reservoirs and genomes."""

import numpy as np
import pytest

import hetswarm as hs
from hetswarm.seeds import generator


@pytest.fixture
def reservoirs():
    return hs.draw_reservoirs(generator(7, 0), 2)


@pytest.fixture
def genome(reservoirs):
    return generator(7, 1).uniform(-1.0, 1.0, reservoirs.genome_length)


def random_genomes(reservoirs, n, seed=11):
    return generator(seed).uniform(-2.0, 2.0, (n, reservoirs.genome_length))
