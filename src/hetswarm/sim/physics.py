"""The rigid-body engine (docs/physics.md): the episode of `hetswarm.model.reference` with MuJoCo moving the bodies.

Sensing (§4), the networks (§5), the wheel commands (§3), the regulator (§8.4) and the metrics (§6)
are the reference's own loop (`run_episode`); only the motion differs. Each robot is the released
Thymio (`models/thymio/model.urdf` of fudavd/EC_swarm): a chassis with its mass and inertia, a
frictionless caster, two wheels on hinges driven in velocity mode with Isaac Gym's gain, on a plane
with no friction of its own (`utils/Simulate_swarm_population.py`). `Thymio` holds every constant
and its source. The plane is unbounded, as §1's world: no walls.

MuJoCo is optional (the `physics` extra): nothing here imports it until an engine is built.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np

from hetswarm import interrupt, limits
from hetswarm.errors import UserError
from hetswarm.model.arenas import wrap
from hetswarm.model.reference import run_episode
from hetswarm.model.task import Task

INSTALL = "pip install 'hetswarm[physics]'"
CLI_ENGINES = {"kernel": "kinematic", "mujoco": "mujoco"}  # run_batch's engine → its name on the command line
MAX_WORKERS = 1024


def check_engine(name: str, workers: int | None = None, needed: bool = False) -> str:
    """`--engine kinematic|mujoco` (and `--workers`) → run_batch's engine name; a missing MuJoCo fails now
    (also under `kinematic` when `needed`: a run that will use MuJoCo anyway)."""
    engines = {cli: engine for engine, cli in CLI_ENGINES.items()}
    if name not in engines:
        raise UserError(f"unknown engine {limits.shown(name)}; valid: {', '.join(engines)}")
    if workers is not None:
        limits.check_count("--workers", workers, 1, MAX_WORKERS)
        if engines[name] != "mujoco" and not needed:
            raise UserError("--workers sets the mujoco engine's processes: give --engine mujoco, or drop --workers")
    if engines[name] == "mujoco" or needed:
        mujoco_module()
    return engines[name]


_WARNINGS: list[str] = []  # MuJoCo's warning texts in this process, newest last (`mujoco_module`)
# warnings after which MuJoCo has reset the simulation (mj_checkPos/Vel/Acc) or dropped contacts:
# the episode's numbers would be those of robots put back at the origin, so it is an error instead
UNSTABLE = ("mjWARN_BADQPOS", "mjWARN_BADQVEL", "mjWARN_BADQACC", "mjWARN_CONTACTFULL", "mjWARN_CNSTRFULL")


def mujoco_module():
    """The `mujoco` package, or one UserError saying how to install it. Its warnings are kept for
    `Physics.move`'s error line instead of printed and appended to MUJOCO_LOG.TXT in the working
    directory (MuJoCo's default)."""
    try:
        import mujoco
    except ImportError:
        raise UserError(f"the mujoco engine needs MuJoCo: {INSTALL}") from None
    if mujoco.get_mju_user_warning() is None:
        mujoco.set_mju_user_warning(lambda text: _WARNINGS.append(text) if len(_WARNINGS) < 100 else None)
    return mujoco


@dataclass(frozen=True)
class Thymio:
    """The released robot's body and Isaac Gym's settings, as MuJoCo can take them (docs/physics.md).

    Masses (kg), inertias (kg m²) and positions (m, in the chassis frame: x forward, z up) are the
    URDF's; the wheel track is the task's axle b (§3), so that a command turns the robot at the ω it
    asks for (the URDF's wheels are 0.095 m apart: `wheel_track=0.095` builds that robot).
    """

    chassis_mass: float = 0.230  # URDF link chassis
    chassis_inertia: tuple[float, float, float] = (1.27232e-4, 1.27232e-4, 2.27232e-4)
    caster_mass: float = 0.025  # URDF link caster, fixed to the chassis
    caster_inertia: float = 2.7e-6
    caster_at: tuple[float, float] = (0.043, -0.021)  # x, z of its collision shape
    caster_radius: float = 0.01  # its visual sphere; the collision cylinder's radius too
    wheel_mass: float = 0.075  # URDF links left_wheel, right_wheel
    wheel_inertia: float = 3.2646e-5
    wheel_radius: float = 0.021
    wheel_at: tuple[float, float] = (-0.027, -0.01)  # x, z of the wheel hinges
    wheel_track: float | None = None  # m between the wheels; None: the task's axle b (§3)
    wheel_speed_limit: float = 7.0  # rad/s, URDF joint limit velocity
    drive_gain: float = 0.025  # N m s/rad: Isaac Gym's DOF `damping` in velocity mode
    drive_effort: float = 0.12  # N m, URDF joint limit effort
    armature: float = 1e-4  # kg m², Isaac Gym's AssetOptions.armature
    wheel_friction: float = 0.5  # PhysX averages the wheel's 1 and the plane's 0
    body_friction: float = 1.0  # robot against robot: PhysX's average of two unit coefficients
    timestep: float = 0.01  # s: 10 steps per control period (convergence: docs/physics.md)

    @property
    def height(self) -> float:
        """Chassis origin above the plane when the wheels touch it (0.031 m)."""
        return self.wheel_radius - self.wheel_at[1]


THYMIO = Thymio()


def robot_xml(i: int, task: Task, body: Thymio) -> str:
    """One robot: planar joints (x, y, yaw) and a height slide, a chassis sphere for robot contacts,
    the caster and two driven wheels."""
    b = task.robot.axle if body.wheel_track is None else body.wheel_track
    wx, wz = body.wheel_at
    cx, cz = body.caster_at
    ci = " ".join(f"{v:.9g}" for v in body.chassis_inertia)
    wi = f"{body.wheel_inertia:.9g} " * 3
    wheel = (
        f'<geom type="sphere" size="{body.wheel_radius:.9g}" contype="0" conaffinity="1" condim="3" '
        f'friction="{body.wheel_friction:.9g} 0 0"/>'
    )
    wheels = "".join(
        f'<body pos="{wx:.9g} {side * b / 2:.9g} {wz:.9g}"><joint name="{name}{i}" type="hinge" axis="0 1 0" '
        f'armature="{body.armature:.9g}"/><inertial pos="0 0 0" mass="{body.wheel_mass:.9g}" diaginertia="{wi}"/>'
        f"{wheel}</body>"
        for name, side in (("left", 1), ("right", -1))
    )
    return (
        f'<body name="robot{i}" pos="0 0 {body.height:.9g}">'
        f'<joint type="slide" axis="1 0 0"/><joint type="slide" axis="0 1 0"/>'
        f'<joint type="slide" axis="0 0 1"/><joint type="hinge" axis="0 0 1"/>'
        f'<inertial pos="0 0 0" mass="{body.chassis_mass:.9g}" diaginertia="{ci}"/>'
        f'<geom type="sphere" size="{task.robot.radius:.9g}" contype="2" conaffinity="2" condim="3" '
        f'friction="{body.body_friction:.9g} 0 0" mass="0"/>'
        f'<body pos="{cx:.9g} 0 {cz:.9g}"><inertial pos="0 0 0" mass="{body.caster_mass:.9g}" '
        f'diaginertia="{(str(body.caster_inertia) + " ") * 3}"/>'
        f'<geom type="sphere" size="{body.caster_radius:.9g}" contype="0" conaffinity="1" condim="1" '
        'friction="0 0 0" mass="0"/></body>'
        f"{wheels}</body>"
    )


def swarm_xml(task: Task, body: Thymio = THYMIO) -> str:
    """The MJCF of a task's swarm: N robots on an unbounded frictionless plane (§1: no walls).

    MuJoCo takes the larger friction and the larger condim of a geom pair: the plane's 0 and 1 leave
    the wheels their own friction and the caster none (a normal force only, condim 1)."""
    check_timestep(task, body)
    n = task.n_robots
    limit = f'forcelimited="true" forcerange="{-body.drive_effort:.9g} {body.drive_effort:.9g}"'
    actuators = "".join(
        f'<velocity joint="{side}{i}" kv="{body.drive_gain:.9g}" {limit}/>'
        for i in range(n)
        for side in ("left", "right")
    )
    return (
        f'<mujoco model="hetswarm"><option timestep="{body.timestep:.9g}" integrator="implicitfast"/>'
        '<worldbody><geom type="plane" size="0 0 1" contype="1" conaffinity="0" condim="1" friction="0 0 0"/>'
        f"{''.join(robot_xml(i, task, body) for i in range(n))}</worldbody>"
        f"<actuator>{actuators}</actuator></mujoco>"
    )


def describe(body: Thymio = THYMIO) -> str:
    """One line for a report: MuJoCo's version and the body's settings that differ between runs."""
    return (
        f"MuJoCo {mujoco_module().__version__}, the released Thymio (hetswarm.sim.physics.Thymio), "
        f"{body.timestep * 1000:g} ms steps"
        + ("" if body.wheel_track is None else f", wheel track {body.wheel_track:g} m")
    )


def check_timestep(task: Task, body: Thymio) -> int:
    """MuJoCo steps per control period: the control period must be a whole number of steps."""
    steps = task.robot.control_dt / body.timestep
    if not body.timestep > 0 or abs(steps - round(steps)) > 1e-9 * steps or round(steps) < 1:
        raise UserError(
            f"the mujoco engine's timestep {body.timestep!r} s must divide the control period {task.robot.control_dt:g} s"
        )
    return int(round(steps))


class Physics:
    """MuJoCo's motion of one swarm: `reset` and `move`, as `hetswarm.model.reference.Kinematic`.

    Each control period sets every wheel's velocity target from the held (u, ω) and steps MuJoCo
    through the period; positions and headings are read from the planar joints after it.
    """

    def __init__(self, task: Task, body: Thymio = THYMIO):
        mujoco = mujoco_module()
        self.mujoco, self.task, self.body = mujoco, task, body
        self.steps = check_timestep(task, body)
        self.model = mujoco.MjModel.from_xml_string(swarm_xml(task, body))
        self.data = mujoco.MjData(self.model)
        n = task.n_robots
        # qpos per robot: x, y, z, yaw, left wheel, right wheel; the wheels' actuators alternate
        self.x, self.y, self.yaw = (np.arange(n) * 6 + k for k in (0, 1, 3))
        self.limit = body.wheel_speed_limit
        self.unstable = [int(getattr(mujoco.mjtWarning, w)) for w in UNSTABLE]

    def reset(self, positions: np.ndarray, headings: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        self.mujoco.mj_resetData(self.model, self.data)
        self.data.qpos[self.x] = positions[:, 0]
        self.data.qpos[self.y] = positions[:, 1]
        self.data.qpos[self.yaw] = headings
        self.mujoco.mj_forward(self.model, self.data)
        # the spawn is sensed as drawn: the engine's state carries it exactly (its float64 qpos)
        return self.state()

    def state(self) -> tuple[np.ndarray, np.ndarray]:
        qpos = self.data.qpos
        return np.stack([qpos[self.x], qpos[self.y]], axis=1), wrap(qpos[self.yaw])

    def wheel_targets(self, u: np.ndarray, omega: np.ndarray) -> np.ndarray:
        """(N, 2) wheel speed targets, rad/s, left and right: §3's clipped wheel speeds over the radius."""
        half = omega * self.task.robot.axle / 2.0  # §3's wheel speeds: u ∓ ω b/2 undo its mapping
        wheels = np.stack([u - half, u + half], axis=1) / self.body.wheel_radius
        return np.clip(wheels, -self.limit, self.limit)

    def move(self, u: np.ndarray, omega: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        self.data.ctrl[:] = self.wheel_targets(u, omega).ravel()
        self.mujoco.mj_step(self.model, self.data, self.steps)
        bad = [i for i in self.unstable if self.data.warning[i].number]
        if bad or not np.isfinite(self.data.qpos).all():
            # MuJoCo resets the data after a bad acceleration, so its state is finite again: the
            # warning's counter is what tells
            what = _WARNINGS[-1].rstrip(".") if bad and _WARNINGS else "NaN in the state"
            raise UserError(
                f"the mujoco engine went unstable (MuJoCo: {what}): a smaller timestep may help "
                "(Thymio(timestep=...), docs/physics.md)"
            )
        return self.state()


def physics_episode(task, networks, genome, pos0, head0, draws, regulator, trace_every, body=THYMIO) -> dict:
    """One episode of `run_episode` with MuJoCo's motion; the same result dict."""
    motion = Physics(task, body)
    return run_episode(task, networks, genome, pos0, head0, draws, regulator, trace_every, motion=motion)


def physics_episodes(
    task: Task, networks, genomes, pos0, head0, draws, regulator, trace_every, workers: int | None = None
) -> list[dict]:
    """Every episode of a batch in MuJoCo, over `workers` processes (default: one per core, at most one
    per episode); each episode is its own model and data, so the results do not depend on `workers`."""
    mujoco_module()  # a missing MuJoCo fails before any worker starts
    e = len(genomes)
    workers = min(e, cores()) if workers is None else int(workers)
    if workers < 1:
        raise UserError(f"workers must be ≥ 1, got {workers!r}")
    jobs = [(genomes[i], pos0[i], head0[i], draws[i]) for i in range(e)]
    if workers == 1 or e == 1:
        out = []
        for job in jobs:
            out.append(physics_episode(task, networks, *job, regulator, trace_every))
            interrupt.check()  # Ctrl-C between episodes (each one checks nothing inside)
        return out
    return _in_processes(task, networks, jobs, regulator, trace_every, min(workers, e))


def cores() -> int:
    """The cores this process may run on (its affinity, where the platform tells it)."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # macOS, Windows
        return os.cpu_count() or 1


_WORKER: dict = {}


def _worker_init(task, networks: dict, regulator, trace_every) -> None:
    import signal

    from hetswarm.model.controllers import Networks

    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the parent's to answer: it ends the pool
    _WORKER.update(task=task, networks=Networks.from_dict(networks), regulator=regulator, trace_every=trace_every)


def _worker_episode(job) -> dict:
    w = _WORKER
    return physics_episode(w["task"], w["networks"], *job, w["regulator"], w["trace_every"])


def _in_processes(task, networks, jobs, regulator, trace_every, workers) -> list[dict]:
    import multiprocessing

    # spawned, not forked: the parent may hold numba's threads, which a fork does not carry safely
    pool = multiprocessing.get_context("spawn").Pool(
        workers, initializer=_worker_init, initargs=(task, networks.to_dict(), regulator, trace_every)
    )
    try:
        pending = [pool.apply_async(_worker_episode, (job,)) for job in jobs]
        out = []
        for p in pending:
            while not p.ready():
                p.wait(0.2)
                interrupt.check()  # a signal ends the pool within 0.2 s (docs/reliability.md)
            out.append(p.get())
        pool.close()
        return out
    finally:
        pool.terminate()
        pool.join()
