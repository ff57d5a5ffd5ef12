"""The mujoco engine held to the kinematic one where they must agree (docs/physics.md, "What agrees").

A single robot drives straight and turns at the commanded (u, ω) of SPEC §3 once its drive has
settled; the sensors read the same positions bit for bit (§4); the fitness of a trace is §6's.
"""

from __future__ import annotations

import math
import sys

import numpy as np
import pytest

from hetswarm.errors import UserError
from hetswarm.model.controllers import KINDS, draw_networks
from hetswarm.model.reference import Kinematic, run_episode
from hetswarm.model.sensors import observe
from hetswarm.model.task import Task
from hetswarm.seeds import generator

mujoco = pytest.importorskip("mujoco")

from hetswarm.sim import physics  # noqa: E402
from hetswarm.sim.batch import run_batch  # noqa: E402

ONE = Task(n_robots=1, counts=(1, 0), duration=2.0)
TOLERANCE = 0.01  # relative, after the drive's time constant (docs/physics.md)


def drive(task: Task, u: float, omega: float, periods: int) -> np.ndarray:
    """Pose (periods + 1, 3) of robot 0 each control period, from (15, 15) heading 0.3, with (u, ω) held."""
    motion = physics.Physics(task)
    pos, head = motion.reset(np.array([[15.0, 15.0]]), np.array([0.3]))
    poses = [(pos[0, 0], pos[0, 1], head[0])]
    for _ in range(periods):
        pos, head = motion.move(np.array([u]), np.array([omega]))
        poses.append((pos[0, 0], pos[0, 1], head[0]))
    return np.array(poses)


def episode_inputs(task: Task, seed: int):
    """Networks, a genome and a spawn near the arena's centre (no §2 spawn rule: any positions do)."""
    nets = draw_networks("reservoir", generator(seed, 0), 2)
    genome = generator(seed, 1).uniform(-1, 1, nets.genome_length)
    rng = generator(seed, 2)
    n = task.n_robots
    return nets, genome, rng.uniform(14, 16, (n, 2)), rng.uniform(-math.pi, math.pi, n)


def time_constant(body: physics.Thymio = physics.THYMIO) -> float:
    """τ = J / k_v of a wheel's velocity drive, J its spin inertia, armature and half the robot's mass at r²."""
    mass = body.chassis_mass + body.caster_mass + 2 * body.wheel_mass
    j = body.wheel_inertia + body.armature + mass / 2 * body.wheel_radius**2
    return j / body.drive_gain


def test_drive_settles_within_one_control_period():
    """The velocity drive's time constant (≈ 9 ms) is far below §3's control period (0.1 s)."""
    assert 5 * time_constant() < ONE.robot.control_dt


def test_straight_drive_at_the_commanded_speed():
    """§3: with ω = 0 the robot drives straight at u, within 1 % once settled (from the 2nd period)."""
    u = 0.1
    poses = drive(ONE, u, 0.0, 20)
    speed = np.hypot(*np.diff(poses[1:, :2], axis=0).T) / ONE.robot.control_dt
    assert np.all(np.abs(speed / u - 1) < TOLERANCE)
    assert abs(poses[-1, 2] - 0.3) < 1e-3  # the heading holds
    direction = math.atan2(poses[-1, 1] - poses[1, 1], poses[-1, 0] - poses[1, 0])
    assert abs(direction - 0.3) < 1e-3  # along the heading


@pytest.mark.parametrize("u, omega", [(0.05, 0.5), (0.025, -0.628), (0.1, 0.3)])
def test_turn_at_the_commanded_rate(u, omega):
    """§3: the heading turns at ω and the chassis centre, 0.027 m ahead of the axle (URDF), moves at
    √(u² + (0.027 ω)²), each within 1 % once settled."""
    poses = drive(ONE, u, omega, 30)
    rate = np.diff(np.unwrap(poses[1:, 2])) / ONE.robot.control_dt
    assert np.all(np.abs(rate / omega - 1) < TOLERANCE)
    lever = -physics.THYMIO.wheel_at[0]
    speed = np.hypot(*np.diff(poses[1:, :2], axis=0).T) / ONE.robot.control_dt
    # a chord of the circle over one period, not its arc: sin(x)/x of half the period's turn
    half = omega * ONE.robot.control_dt / 2
    expected = math.hypot(u, lever * omega) * math.sin(half) / half
    assert np.all(np.abs(speed / expected - 1) < TOLERANCE)


def test_wheel_targets_are_the_clipped_wheel_speeds():
    """§3's clipped wheel speeds, over the wheel radius, are the drives' targets (rad/s)."""
    task = Task(n_robots=2, counts=(1, 1), duration=1.0)
    motion = physics.Physics(task)
    u, omega = np.array([0.14, 0.025]), np.array([0.0, 0.628])
    targets = motion.wheel_targets(u, omega)
    b, r = task.robot.axle, physics.THYMIO.wheel_radius
    np.testing.assert_allclose(targets, np.array([[0.14, 0.14], [0.025 - 0.628 * b / 2, 0.025 + 0.628 * b / 2]]) / r)


def test_reset_state_is_the_spawn_bit_for_bit():
    """§4: the engine's state after reset is the spawn, so both engines sense the same inputs first."""
    task = Task(n_robots=6, counts=(3, 3), duration=1.0)
    rng = generator(5, 0)
    pos, head = rng.uniform(14, 16, (6, 2)), rng.uniform(-math.pi, math.pi, 6)
    got_pos, got_head = physics.Physics(task).reset(pos, head)
    assert np.array_equal(got_pos, pos) and np.array_equal(got_head, head)
    kin_pos, kin_head = Kinematic(task).reset(pos, head)
    assert np.array_equal(observe(got_pos, got_head, task.field), observe(kin_pos, kin_head, task.field))


def test_first_frame_and_sensing_are_the_same_in_both_engines():
    """§4, §6: the traced spawn frames agree bit for bit; the episode's inputs are `observe` of the state."""
    task = Task(n_robots=4, counts=(2, 2), duration=0.5, r_dist=0.1)
    nets, genome, pos, head = episode_inputs(task, 1)
    kin = run_episode(task, nets, genome, pos, head, trace_every=1)
    phy = run_episode(task, nets, genome, pos, head, trace_every=1, motion=physics.Physics(task))
    for a, b in zip(kin["frames"][0], phy["frames"][0]):
        assert np.array_equal(a, b)


def test_fitness_of_a_trace_is_section_6s():
    """§6: the mujoco episode's fitness and order are the means of the light and order of its traced states."""
    from hetswarm.model.metrics import order_per_robot
    from hetswarm.model.sensors import neighbours

    task = Task(n_robots=5, counts=(3, 2), duration=1.0, r_dist=0.2)
    nets, genome, pos, head = episode_inputs(task, 2)
    out = run_episode(task, nets, genome, pos, head, trace_every=1, motion=physics.Physics(task))
    frames = out["frames"][1:]  # the states after each move, t = 1 … T
    light = np.array([task.field.light(f[0]).mean() for f in frames])
    order = np.array([order_per_robot(f[1], neighbours(f[0], task.robot.sense_range)).mean() for f in frames])
    assert out["fitness"] == light.mean() / 255.0
    assert out["order"] == order.mean()


def test_batch_is_the_same_whatever_the_workers():
    """§9: each episode is its own MuJoCo model and data; processes do not change a number."""
    task = Task(n_robots=4, counts=(2, 2), duration=1.0, r_dist=0.2)
    nets = draw_networks("reservoir", generator(3, 0), 2)
    genome = generator(3, 1).uniform(-1, 1, nets.genome_length)
    one = run_batch(task, nets, genome, [1, 2], engine="mujoco", workers=1)
    two = run_batch(task, nets, genome, [1, 2], engine="mujoco", workers=2)
    assert np.array_equal(one.fitness, two.fitness) and np.array_equal(one.order, two.order)


def test_robots_do_not_pass_through_each_other():
    """Robot–robot contacts are MuJoCo's: two robots driven head-on stay ≥ 2 r apart (less a mm of soft contact)."""
    task = Task(n_robots=2, counts=(1, 1), duration=1.0)
    motion = physics.Physics(task)
    motion.reset(np.array([[15.0, 15.0], [15.3, 15.0]]), np.array([0.0, math.pi]))
    for _ in range(40):
        pos, _ = motion.move(np.array([0.1, 0.1]), np.array([0.0, 0.0]))
        assert np.hypot(*(pos[1] - pos[0])) > task.robot.contact_distance - 2e-3


def test_missing_mujoco_is_one_line(monkeypatch):
    """Without MuJoCo, the engine says how to install it."""
    monkeypatch.setitem(sys.modules, "mujoco", None)  # `import mujoco` raises ImportError
    with pytest.raises(UserError, match=r"pip install 'hetswarm\[physics\]'"):
        physics.check_engine("mujoco")


def test_an_unstable_simulation_is_one_line_and_writes_no_log(tmp_path, monkeypatch):
    """MuJoCo resets a simulation whose accelerations blow up (its state is finite again, the robots
    back at the origin): the engine names it instead of scoring that episode, and MuJoCo's warning
    does not land in MUJOCO_LOG.TXT in the user's directory."""
    monkeypatch.chdir(tmp_path)
    stiff = physics.Thymio(timestep=0.05, drive_gain=1e6, armature=0.0, drive_effort=1e9)
    motion = physics.Physics(Task(), stiff)
    rng = np.random.default_rng(0)
    motion.reset(rng.uniform(-1.0, 1.0, (20, 2)), np.zeros(20))
    with pytest.raises(UserError, match="went unstable .*QACC.*smaller timestep") as err:
        for _ in range(50):
            motion.move(np.full(20, 0.14), np.full(20, 3.0))
    assert "\n" not in str(err.value)
    assert list(tmp_path.iterdir()) == []


def test_bad_timestep_is_refused():
    with pytest.raises(UserError, match="must divide the control period"):
        physics.Physics(ONE, physics.Thymio(timestep=0.03))


def test_a_signal_stops_the_batch_between_episodes(monkeypatch):
    """docs/reliability.md: a stop requested while episodes run ends the batch at the next episode."""
    from hetswarm import interrupt

    task = Task(n_robots=3, counts=(2, 1), duration=0.5)
    nets = draw_networks("reservoir", generator(4, 0), 2)
    genome = generator(4, 1).uniform(-1, 1, nets.genome_length)
    ran = []
    real = physics.physics_episode

    def counted(*args, **kwargs):
        ran.append(1)
        interrupt.STOP.set()  # as the handler does when Ctrl-C arrives
        return real(*args, **kwargs)

    monkeypatch.setattr(physics, "physics_episode", counted)
    try:
        with pytest.raises(interrupt.Interrupted):
            run_batch(task, nets, genome, [1, 2, 3], engine="mujoco", workers=1)
    finally:
        interrupt.STOP.clear()
    assert len(ran) == 1


def test_step_api_under_mujoco_reproduces_the_batch():
    """docs/rl.md: a controller's actions through SwarmBatch(engine='mujoco') give run_batch's numbers
    (the same motion and sensing; the §6 sums added period by period, so equal to rounding)."""
    from hetswarm.sim.step import SwarmBatch

    task = Task(n_robots=4, counts=(2, 2), duration=1.0, r_dist=0.2)
    nets, genome, _, _ = episode_inputs(task, 6)
    weights = nets.weights(genome)
    batch = SwarmBatch(task, 2, engine="mujoco")
    obs, _ = batch.reset([11, 12])
    for _ in range(task.n_steps):
        actions = np.stack([nets.forward(weights, o, task.groups) for o in obs])
        obs, rewards, _, truncated, _ = batch.step(actions)
    assert truncated.all() and rewards.shape == (2, 4)
    got, want = batch.result(), run_batch(task, nets, genome, [11, 12], engine="mujoco", workers=1)
    np.testing.assert_allclose(got.fitness, want.fitness, rtol=1e-12)
    np.testing.assert_allclose(got.group_order, want.group_order, rtol=1e-12)


@pytest.mark.parametrize("kind", sorted(KINDS))
def test_every_controller_kind_runs_in_mujoco(kind):
    """§5: the networks are the reference's own code under either engine; the same spawn is sensed first."""
    task = Task(n_robots=4, counts=(2, 2), duration=0.3, r_dist=0.2, controller=kind)
    nets = draw_networks(kind, generator(7, 0), 2)
    genome = generator(7, 1).uniform(-1, 1, nets.genome_length)
    phy = run_batch(task, nets, genome, [5], engine="mujoco", trace=True, workers=1)
    kin = run_batch(task, nets, genome, [5], engine="reference", trace=True)
    assert np.isfinite(phy.fitness).all() and 0 <= phy.fitness[0] <= 1
    assert np.array_equal(phy.trace["positions"][:, 0], kin.trace["positions"][:, 0])
