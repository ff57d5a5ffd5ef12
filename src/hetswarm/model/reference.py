"""The readable NumPy reference of one episode, line by line as SPEC §3–§6 say.

Clarity lives here; speed lives in `hetswarm.sim.kernel`. Tests hold the two to each other.
The motion is a swappable part (`Kinematic` here, MuJoCo's rigid bodies in `hetswarm.sim.physics`,
docs/physics.md): sensing, networks, wheel commands and metrics are this one loop for both.
"""

from __future__ import annotations

import warnings

import numpy as np

from hetswarm.model.controllers import Networks
from hetswarm.model.fitness import EpisodeMeans, fitness_function
from hetswarm.model.metrics import G_MAX, group_means, order_per_robot
from hetswarm.model.regulator import Regulator
from hetswarm.model.robot import resolve_collisions, unicycle_step, wheel_commands
from hetswarm.model.sensors import neighbours, observe
from hetswarm.model.statistics import Periods, statistics_of
from hetswarm.model.task import Task


class Kinematic:
    """§3's motion: exact unicycle arcs with the held (u, ω), then one collision pass, per substep."""

    def __init__(self, task: Task):
        self.params = task.robot

    def reset(self, positions: np.ndarray, headings: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Start from positions (N, 2), headings (N,); returns the state the robots sense first."""
        self.pos, self.head = positions.astype(np.float64).copy(), headings.astype(np.float64).copy()
        return self.pos, self.head

    def move(self, u: np.ndarray, omega: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """One control period with forward speeds u (N,) m/s and turn rates ω (N,) rad/s held."""
        params = self.params
        for _ in range(params.substeps):  # §3: exact arcs, then one collision pass
            self.pos, self.head = unicycle_step(self.pos, self.head, u, omega, params.substep_dt)
            resolve_collisions(self.pos, params.contact_distance)
        return self.pos, self.head


def run_episode(
    task: Task,
    networks: Networks,
    genome: np.ndarray,
    positions: np.ndarray,
    headings: np.ndarray,
    regulator_draws: np.ndarray | None = None,
    regulator: Regulator | None = None,
    trace_every: int = 0,
    motion=None,
) -> dict:
    """One episode from a given spawn; returns the metrics of §6 (fitness by `task.fitness`) and,
    if `trace_every`, the trace.

    `regulator_draws` (updates, N) are the U[0, 1) numbers of the adaptive controller (§8.4).
    `motion`: what moves the bodies (`reset`, `move` as `Kinematic`'s); §3's kinematics by default.
    """
    arena, params, ceil = task.field, task.robot, task.fidelity.light_ceil
    weights = networks.weights(genome)
    k = networks.n_groups
    motion = Kinematic(task) if motion is None else motion
    pos, head = motion.reset(positions, headings)
    network = task.groups.copy()
    period = regulator.period_steps(params.control_dt) if regulator is not None else 0
    light = arena.light(pos, ceil)
    steps = task.n_steps
    l_t, l_t_group = np.empty(steps), np.empty((steps, k))
    phi_t, phi_t_group = np.empty(steps), np.empty((steps, k))
    stats = statistics_of(task.fitness)  # what the fitness reads beside §6's means (docs/tasks.md)
    periods = [] if stats else None  # the state after each move, for them
    frames = [] if trace_every else None
    if trace_every:
        frames.append((pos.copy(), head.copy(), network.copy(), light.copy()))

    for t in range(steps):
        if regulator is not None and t % period == 0:
            # §8.4: each robot independently expresses group 0's network with P_green(ℓ)
            network = np.where(regulator_draws[t // period] < regulator.probability(light), 0, 1)
        inputs = observe(pos, head, arena, params, ceil)  # §4: sensed at the start of the period
        u, omega = wheel_commands(networks.forward(weights, inputs, network), params)
        pos, head = motion.move(u, omega)
        # §6: metrics on the state after the move
        light = arena.light(pos, ceil)
        phi = order_per_robot(head, neighbours(pos, params.sense_range))
        l_t[t], l_t_group[t] = light.mean(), group_means(light, network, k)
        phi_t[t], phi_t_group[t] = phi.mean(), group_means(phi, network, k)
        if stats:
            periods.append((pos.copy(), head.copy(), network.copy(), light.copy(), phi.copy()))
        if trace_every and (t + 1) % trace_every == 0:
            frames.append((pos.copy(), head.copy(), network.copy(), light.copy()))

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # an empty group's mean is NaN (§6)
        values = {}
        if stats:
            record = Periods(*(np.array(column) for column in zip(*periods, strict=True)))
            values = {s.name: s.reference(record, s.constants(task, k)) for s in stats}
        means = EpisodeMeans(
            l_t.mean(), phi_t.mean(), np.nanmean(l_t_group, axis=0), np.nanmean(phi_t_group, axis=0), values
        )
    fit, group_fit = fitness_function(task.fitness).of(means)
    result = {
        "fitness": fit,
        "group_fitness": group_fit,
        "order": means.order,
        "group_order": means.group_order,
        "light": means.light / G_MAX,
        "group_light": means.group_light / G_MAX,
        "statistics": values,
    }
    if trace_every:
        result["frames"] = frames
        result["light_t"], result["group_light_t"] = l_t, l_t_group
        result["order_t"], result["group_order_t"] = phi_t, phi_t_group
    return result
