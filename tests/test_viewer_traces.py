"""Short traces shared by the viewer and video tests (helpers only; no tests here)."""

from __future__ import annotations

import functools

import numpy as np

import hetswarm as hs
from hetswarm.seeds import generator


@functools.cache
def _cached(kind: str) -> dict:
    if kind == "pair":  # 2 episodes, 8 robots 4:4, 4 s
        task = hs.Task(duration=4.0, n_robots=8, counts=(4, 4), r_dist=0.5)
        res = hs.draw_reservoirs(generator(5, 0), 2)
        return hs.run_batch(task, res, generator(5, 1).uniform(-1, 1, res.genome_length), [1, 2], trace=True).trace
    if kind == "adaptive":  # networks switch every second (§8.4)
        task = hs.Task(duration=4.0, n_robots=10, counts=(5, 5), r_dist=0.5)
        res = hs.draw_reservoirs(generator(6, 0), 2)
        reg = hs.regulator_preset("paper").with_period(1.0)
        return hs.run_batch(
            task, res, generator(6, 1).uniform(-1, 1, res.genome_length), [3], regulator=reg, trace=True, trace_every=2
        ).trace
    if kind == "one":  # a single robot, K = 1
        task = hs.Task(duration=2.0, n_robots=1, counts=(1,))
        res = hs.draw_reservoirs(generator(7, 0), 1)
        return hs.run_batch(task, res, generator(7, 1).uniform(-1, 1, res.genome_length), [4], trace=True).trace
    if kind == "three":  # K = 3 groups
        task = hs.Task(duration=2.0, n_robots=6, counts=(2, 2, 2), r_dist=0.25)
        res = hs.draw_reservoirs(generator(8, 0), 3)
        return hs.run_batch(task, res, generator(8, 1).uniform(-1, 1, res.genome_length), [5], trace=True).trace
    if kind == "outside":  # half the swarm moved off the arena (§1: robots may leave it)
        trace = {name: np.array(value, copy=True) for name, value in _cached("pair").items()}
        trace["positions"][:, :, ::2, 0] -= 25.0
        trace["positions"][:, :, 1::4, 1] += 20.0
        return trace
    raise KeyError(kind)


def trace_of(kind: str) -> dict:
    """A fresh copy of one of the cached traces: pair, adaptive, one, three, outside."""
    return {name: np.array(value, copy=True) for name, value in _cached(kind).items()}


def long_trace(seconds: float = 600.0, n_robots: int = 50, seed: int = 0) -> dict:
    """A synthetic full-length trace (random walks, networks switching): worst case for file size."""
    rng = np.random.default_rng(seed)
    frames = int(round(seconds / 0.1)) + 1
    steps = rng.normal(0.0, 0.01, (1, frames, n_robots, 2)).astype(np.float32)
    positions = (15.0 + rng.uniform(-3, 3, (1, 1, n_robots, 2)) + np.cumsum(steps, axis=1)).astype(np.float32)
    base = _cached("pair")
    t = frames - 1
    return {
        "positions": positions,
        "headings": rng.uniform(-np.pi, np.pi, (1, frames, n_robots)).astype(np.float32),
        "network": rng.integers(0, 2, (1, frames, n_robots)).astype(np.int8),
        "light": rng.uniform(0, 255, (1, frames, n_robots)).astype(np.float32),
        "time": (np.arange(frames) * 0.1).astype(np.float32),
        "groups": np.repeat([0, 1], [n_robots // 2, n_robots - n_robots // 2]).astype(np.int8),
        "counts": np.array([n_robots // 2, n_robots - n_robots // 2]),
        "adaptive": np.asarray(True),
        "swarm_light": rng.uniform(0, 255, (1, t)).astype(np.float32),
        "group_light": rng.uniform(0, 255, (1, t, 2)).astype(np.float32),
        "order": rng.uniform(0, 1, (1, t)).astype(np.float32),
        "group_order": rng.uniform(0, 1, (1, t, 2)).astype(np.float32),
        "metric_time": (np.arange(1, t + 1) * 0.1).astype(np.float32),
        "fitness": np.array([0.4]),
        "field": base["field"],
        "cell": base["cell"],
        "source": base["source"],
        "arena": base["arena"],
        "dt": base["dt"],
        "sense_range": base["sense_range"],
        "radius": base["radius"],
    }
