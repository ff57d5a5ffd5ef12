"""The mujoco engine's speed and its timestep's convergence (docs/physics.md, "Speed"):
python benchmarks/bench_physics.py [--repeats R] [--duration S] [--robots N] [--convergence].

Speed: one episode of the training configuration (20 robots, `circle`, r_dist 1, 600 s) with a
seeded random reservoir genome, on one core (no worker processes), `repeats` times; the median and
the minimum wall time, and robot-control-periods per second (N × T / time), beside the kinematic
NumPy reference of the same episode (the loop the engine shares) for scale. Target: ≤ 20 s.

Convergence (`--convergence`): one robot turning with (u, ω) = (0.05, 0.5) for 10 s at timesteps
of 1, 2, 5 and 10 ms; the pose at 10 s and its distance from the 1 ms one.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import time

import numpy as np

import hetswarm as hs
from hetswarm.model.controllers import draw_networks
from hetswarm.model.reference import run_episode
from hetswarm.model.spawn import spawn
from hetswarm.seeds import SPAWN, generator, seed_sequence
from hetswarm.sim import physics


def episode_setup(robots: int, duration: float, seed: int = 0):
    task = hs.Task(n_robots=robots, counts=(robots - robots // 2, robots // 2), duration=duration)
    networks = draw_networks(task.controller, generator(seed), task.n_groups)
    genome = generator(seed + 1).uniform(-1.0, 1.0, networks.genome_length)
    pos, head = spawn(task.field, task.n_robots, task.r_dist, generator(seed_sequence(seed, 2), SPAWN))
    return task, networks, genome, pos, head


def speed(repeats: int, duration: float, robots: int) -> dict:
    task, networks, genome, pos, head = episode_setup(robots, duration)
    rcp = task.n_robots * task.n_steps
    out = {"robots": robots, "duration_s": duration, "timestep_s": physics.THYMIO.timestep, "load": os.getloadavg()}
    for engine in ("mujoco", "reference"):
        times = []
        for _ in range(repeats):
            motion = physics.Physics(task) if engine == "mujoco" else None
            start = time.perf_counter()
            run_episode(task, networks, genome, pos, head, motion=motion)
            times.append(time.perf_counter() - start)
        median = statistics.median(times)
        out[engine] = {"episode_s": median, "min_s": min(times), "rcp_per_s": rcp / median, "times_s": times}
    return out


def convergence() -> dict:
    task = hs.Task(n_robots=1, counts=(1, 0), duration=10.0)
    poses = {}
    for dt in (0.001, 0.002, 0.005, 0.01):
        motion = physics.Physics(task, physics.Thymio(timestep=dt))
        motion.reset(np.array([[15.0, 15.0]]), np.array([0.0]))
        for _ in range(task.n_steps):
            pos, head = motion.move(np.array([0.05]), np.array([0.5]))
        poses[dt] = (float(pos[0, 0]), float(pos[0, 1]), float(head[0]))
    ref = np.array(poses[0.001])
    return {
        f"{dt * 1000:g} ms": {"pose": p, "position_error_m": float(np.hypot(*(np.array(p[:2]) - ref[:2])))}
        for dt, p in poses.items()
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--duration", type=float, default=600.0)
    ap.add_argument("--robots", type=int, default=20)
    ap.add_argument("--convergence", action="store_true")
    args = ap.parse_args()
    report = convergence() if args.convergence else speed(args.repeats, args.duration, args.robots)
    print(json.dumps(report, indent=2))


if __name__ == "__main__":
    main()
