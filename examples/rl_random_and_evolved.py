"""A random policy and an evolved controller through each RL interface of hetswarm (docs/rl.md).

    .venv/bin/python examples/rl_random_and_evolved.py                       # a drawn controller, 20 s episodes
    .venv/bin/python examples/rl_random_and_evolved.py --controller runs/x/best.json --duration 600

The evolved controller is a `SavedController` file (`hetswarm evolve` writes one per run), or, without
one, random reservoirs and output weights drawn from a seed. Its NumPy forward pass turns each robot's
9 inputs into (v, w); through every interface it plays the very episode `run_batch` plays for the
same seed, so each line ends with the fitness `run_batch` reports (equal to 1e-12).
"""

from __future__ import annotations

import argparse

import numpy as np

import hetswarm as hs
from hetswarm.controller import SavedController
from hetswarm.envs import ENV_ID, SwarmVectorEnv, parallel_env
from hetswarm.seeds import generator
from hetswarm.sim.batch import run_batch
from hetswarm.sim.step import SwarmBatch


def evolved(path: str | None, duration: float, seed: int):
    """(task, networks, weights (K, genes), genome) of a saved controller, or of a drawn one."""
    if path:
        saved = SavedController.load(path)
        task = saved.task.replace(duration=duration)
        return task, saved.networks, saved.networks.weights(saved.genome), saved.genome
    task = hs.Task(duration=duration)
    networks = hs.draw_reservoirs(generator(seed, 0), 2)
    genome = generator(seed, 1).uniform(-1.0, 1.0, networks.genome_length)
    return task, networks, networks.weights(genome), genome


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--controller", help="a SavedController .json (default: one drawn from --seed)")
    parser.add_argument("--duration", type=float, default=20.0, help="episode seconds (the paper: 600)")
    parser.add_argument("--seed", type=int, default=1, help="the episode seed (and the drawn controller's)")
    parser.add_argument("--episodes", type=int, default=4, help="episodes of the batched interfaces")
    args = parser.parse_args(argv)
    task, networks, weights, genome = evolved(args.controller, args.duration, args.seed)
    policy_rng = generator(args.seed, 2)  # the random policy's own generator (SPEC §9)
    seeds = [args.seed + i for i in range(args.episodes)]
    want = run_batch(task, networks, genome, seeds).fitness
    print(f"{task.n_robots} robots, {task.duration:g} s; run_batch fitness of seeds {seeds}: {np.round(want, 6)}")

    # 1. the batched step API: arrays in, arrays out
    batch = SwarmBatch(task, args.episodes)
    for name in ("random", "evolved"):
        obs, info = batch.reset(seeds)
        done = False
        while not done:
            if name == "random":
                actions = policy_rng.uniform(-1.0, 1.0, (args.episodes, task.n_robots, 2))
            else:
                actions = np.stack([networks.forward(weights, obs[e], info["network"][e]) for e in range(len(seeds))])
            obs, rewards, terminated, truncated, info = batch.step(actions)
            done = truncated.all()
        print(f"step API      {name:>7}: fitness {np.round(batch.result().fitness, 6)}")

    # 2. Gymnasium, one episode: one shared policy drives all N robots
    import gymnasium

    env = gymnasium.make(ENV_ID, task=task)
    for name in ("random", "evolved"):
        env.action_space.seed(args.seed)
        obs, info = env.reset(seed=seeds[0])
        ret, truncated = 0.0, False
        while not truncated:
            action = env.action_space.sample() if name == "random" else networks.forward(weights, obs, info["network"])
            obs, reward, terminated, truncated, info = env.step(action)
            ret += reward
        fit = info["episode_result"]["fitness"]
        print(f"SwarmEnv      {name:>7}: return {ret:.3f} = T × fitness {fit:.6f}")

    # 3. Gymnasium vector env: all episodes in one batched kernel call per step
    vec = SwarmVectorEnv(args.episodes, task=task)
    obs, info = vec.reset(seed=seeds[0])  # episode i gets seed seeds[0] + i, as SyncVectorEnv would
    truncated = np.zeros(args.episodes, dtype=bool)
    while not truncated.all():
        actions = np.stack([networks.forward(weights, obs[e], info["network"][e]) for e in range(args.episodes)])
        obs, rewards, terminated, truncated, info = vec.step(actions)
    print(f"SwarmVectorEnv evolved: fitness {np.round(info['episode_result']['fitness'], 6)}")

    # 4. PettingZoo: one agent per robot
    par = parallel_env(task)
    for i, agent in enumerate(par.possible_agents):
        par.action_space(agent).seed(args.seed + i)
    for name in ("random", "evolved"):
        obs, infos = par.reset(seed=seeds[0])
        while par.agents:
            if name == "random":
                actions = {agent: par.action_space(agent).sample() for agent in par.agents}
            else:
                rows = np.stack([obs[agent] for agent in par.possible_agents])
                network = np.array([infos[agent]["network"] for agent in par.possible_agents])
                out = networks.forward(weights, rows, network)
                actions = {agent: out[i] for i, agent in enumerate(par.possible_agents)}
            obs, rewards, terminations, truncations, infos = par.step(actions)
        print(f"PettingZoo    {name:>7}: fitness {infos['robot_0']['episode_fitness']:.6f}")


if __name__ == "__main__":
    main()
