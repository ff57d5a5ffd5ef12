"""Throughput of the step API and the RL environments (docs/rl.md; a benchmark, not a test).

    .venv/bin/python benchmarks/bench_rl.py                 # ~1 min on 2 cores
    .venv/bin/python benchmarks/bench_rl.py --repeats 9 --json bench_rl.json

1. The batched step API (`hetswarm.sim.step.SwarmBatch`) at E = 90 episodes × N = 20 robots of the
   paper's task: agent-steps per second (E · N robot-control-periods per `step`), timing `step`
   itself, the Python call included (action checks, the kernel, the observation, reward and info
   arrays), for 1 and 2 numba threads and with copy=True (new arrays, the default) or copy=False.
   Actions are drawn before timing: the policy's cost is the caller's. Target: ≥ 2 million.
2. The kernel call alone at the same size (what the Python around it adds is the difference).
3. Per-step time of one `SwarmEnv`, of the PettingZoo env (dict in, dicts out) and of
   `SwarmVectorEnv` at E = 90.

Each figure is the median of --repeats timed blocks of --steps steps, after a warm-up (compilation).
On a shared machine the spread is wide: report the median, and say so.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time

import numba


def _median_rate(run, repeats: int) -> tuple[float, list[float]]:
    times = [run() for _ in range(repeats)]
    return statistics.median(times), times


def batched(episodes: int, robots: int, steps: int, repeats: int, threads: int, copy: bool) -> dict:
    import hetswarm as hs
    from hetswarm.seeds import generator
    from hetswarm.sim.step import SwarmBatch

    task = hs.Task(n_robots=robots, counts=(robots // 2, robots - robots // 2))
    batch = SwarmBatch(task, episodes, threads=threads, copy=copy)
    batch.reset(list(range(episodes)))
    actions = generator(0).uniform(-1.0, 1.0, (16, episodes, robots, 2))
    for i in range(10):  # compile and warm up
        batch.step(actions[i % 16])

    def block() -> float:
        if batch.t + steps > batch.n_steps:
            batch.reset(list(range(episodes)))
        start = time.perf_counter()
        for i in range(steps):
            batch.step(actions[i % 16])
        return (time.perf_counter() - start) / steps

    def kernel_block() -> float:
        if batch.t + steps > batch.n_steps:
            batch.reset(list(range(episodes)))
        start = time.perf_counter()
        for _ in range(steps):
            batch._call(batch.t, batch.t + 1)
            batch.t += 1
        return (time.perf_counter() - start) / steps

    per_step, times = _median_rate(block, repeats)
    kernel, _ = _median_rate(kernel_block, repeats)
    return {
        "episodes": episodes,
        "robots": robots,
        "threads": threads,
        "copy": copy,
        "step_us": per_step * 1e6,
        "agent_steps_per_s": episodes * robots / per_step,
        "spread_agent_steps_per_s": [episodes * robots / t for t in (max(times), min(times))],
        "kernel_only_us": kernel * 1e6,
    }


def env_overheads(steps: int, repeats: int, episodes: int) -> dict:
    from hetswarm.envs import SwarmEnv, SwarmVectorEnv, parallel_env
    from hetswarm.seeds import generator

    actions = generator(1).uniform(-1.0, 1.0, (16, 20, 2))
    out = {}
    single = SwarmEnv()
    single.reset(seed=0)
    par = parallel_env()
    par.reset(seed=0)
    agents = par.possible_agents
    by_agent = [{a: actions[k, i] for i, a in enumerate(agents)} for k in range(16)]
    vec = SwarmVectorEnv(episodes)
    vec.reset(seed=0)
    vec_actions = generator(2).uniform(-1.0, 1.0, (4, episodes, 20, 2))
    for name, env, step, args in (
        ("SwarmEnv", single, single.step, actions),
        ("PettingZoo parallel_env", par, par.step, by_agent),
        (f"SwarmVectorEnv ({episodes} episodes)", vec, vec.step, vec_actions),
    ):
        for i in range(10):
            step(args[i % len(args)])

        def block(step=step, args=args, env=env) -> float:
            if env.batch.t + steps > env.batch.n_steps:
                env.reset(seed=0)
            start = time.perf_counter()
            for i in range(steps):
                step(args[i % len(args)])
            return (time.perf_counter() - start) / steps

        per_step, _ = _median_rate(block, repeats)
        out[name] = {"step_us": per_step * 1e6}
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=90)
    parser.add_argument("--robots", type=int, default=20)
    parser.add_argument("--steps", type=int, default=200, help="steps per timed block")
    parser.add_argument("--repeats", type=int, default=7, help="timed blocks; the median is reported")
    parser.add_argument("--json", help="also write the figures to this file")
    args = parser.parse_args()
    threads = sorted({1, numba.config.NUMBA_NUM_THREADS})
    rows = [
        batched(args.episodes, args.robots, args.steps, args.repeats, t, copy)
        for t in threads
        for copy in (True, False)
    ]
    print(f"step API, {args.episodes} episodes × {args.robots} robots, median of {args.repeats} × {args.steps} steps")
    print(
        f"{'threads':>7} {'copy':>5} {'µs/step':>9} {'M agent-steps/s':>16} {'(slowest, fastest)':>20} {'kernel µs':>10}"
    )
    for r in rows:
        low, high = (x / 1e6 for x in r["spread_agent_steps_per_s"])
        print(
            f"{r['threads']:>7} {r['copy']!s:>5} {r['step_us']:>9.0f} {r['agent_steps_per_s'] / 1e6:>16.2f} "
            f"{f'({low:.2f}, {high:.2f})':>20} {r['kernel_only_us']:>10.0f}"
        )
    envs = env_overheads(args.steps, args.repeats, args.episodes)
    print("environments, per step (20 robots):")
    for name, r in envs.items():
        print(f"  {name:<32} {r['step_us']:>8.0f} µs")
    if args.json:
        with open(args.json, "w", encoding="utf-8") as f:
            json.dump({"step_api": rows, "envs": envs, "cores": numba.config.NUMBA_NUM_THREADS}, f, indent=2)


if __name__ == "__main__":
    main()
