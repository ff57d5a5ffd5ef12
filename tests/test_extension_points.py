"""Extension points (docs/extending.md): controllers and fitness functions by name, one Task, [robot] in TOML.

Every registered controller kind and fitness function goes through the same checks here, so a
new kind or fitness is tested without new test code (the style of evosax's registry fixture).
"""

import dataclasses
import json
import math
import types

import numba
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numba import njit

import hetswarm as hs
from conftest import run_cli
from hetswarm.config import load_config
from hetswarm.controller import SavedController, load_networks, save_networks
from hetswarm.model import controllers
from hetswarm.model.controllers import KINDS, ControllerKind, Networks, draw_networks
from hetswarm.model.fitness import FITNESS, EpisodeMeans, fitness_function
from hetswarm.model.regulator import regulator_preset
from hetswarm.seeds import generator, seed_sequence

SHORT = hs.Task(n_robots=8, counts=(5, 3), duration=3.0)


def _genomes(networks, n, seed=5):
    return generator(seed).uniform(-1.5, 1.5, (n, networks.genome_length))


def _check_kind_against_reference(kind: str, hidden: int = 5) -> None:
    """§5: kernel and NumPy reference agree for a kind, fixed groups and the adaptive switch."""
    networks = draw_networks(kind, generator(1, 0), 2, hidden)
    task = SHORT.replace(controller=kind)
    seeds = [seed_sequence(3, e) for e in range(3)]
    genomes = _genomes(networks, 3)
    for regulator in (None, regulator_preset("paper").with_period(1.0)):
        fast = hs.run_batch(task, networks, genomes, seeds, regulator=regulator, trace=True)
        ref = hs.run_batch(task, networks, genomes, seeds, regulator=regulator, trace=True, engine="reference")
        np.testing.assert_allclose(fast.trace["positions"], ref.trace["positions"], atol=1e-5)
        for name in ("fitness", "group_fitness", "order", "group_order", "light", "group_light"):
            np.testing.assert_allclose(getattr(fast, name), getattr(ref, name), atol=1e-9, err_msg=name)


@pytest.mark.parametrize("kind", list(KINDS))
def test_every_registered_controller_kind_agrees_with_the_reference(kind):
    _check_kind_against_reference(kind)


@pytest.mark.parametrize("kind", list(KINDS))
def test_every_kind_draws_its_fixed_arrays_from_the_seed_and_round_trips_them(kind, tmp_path):
    """§5, §9: the fixed arrays come from the run's generator only; the .npz holds exactly them."""
    a, b = draw_networks(kind, generator(4), 3, 6), draw_networks(kind, generator(4), 3, 6)
    assert a.fixed.keys() == b.fixed.keys() == KINDS[kind].fixed(3, 6).keys()
    assert all(np.array_equal(a.fixed[k], b.fixed[k]) for k in a.fixed)
    save_networks(tmp_path / "n.npz", a)
    back = load_networks(tmp_path / "n.npz", kind, 3, 6)
    assert all(back.fixed[k].tobytes() == a.fixed[k].tobytes() for k in a.fixed)
    assert Networks.from_dict(a.to_dict()).genome_length == a.genome_length == 3 * KINDS[kind].genes(6)


@pytest.mark.parametrize("kind", list(KINDS))
def test_every_kind_outputs_stay_in_minus_1_1_and_depend_on_the_genome(kind):
    """§3: the controller's outputs (v, w) are in [−1, 1]; each group block moves its own robots."""
    networks = draw_networks(kind, generator(2), 2, 9)
    inputs = generator(3).uniform(-1, 1, (6, 9))
    network = np.array([0, 0, 0, 1, 1, 1])
    genome = _genomes(networks, 1)[0] * 3
    y = networks.forward(networks.weights(genome), inputs, network)
    assert y.shape == (6, 2) and np.all(np.abs(y) <= 1.0)
    changed = genome.copy()
    changed[networks.genes_per_group :] += 1.0  # group 1's block only
    z = networks.forward(networks.weights(changed), inputs, network)
    assert np.array_equal(y[:3], z[:3]) and not np.allclose(y[3:], z[3:])


def test_a_registered_kind_cannot_be_changed_in_place():
    """The registry holds frozen kinds: a plugin replaces a kind by registering a new name, not by editing one."""
    import dataclasses

    with pytest.raises(dataclasses.FrozenInstanceError):
        KINDS["reservoir"].act = KINDS["mlp"].act


def test_reservoir_is_the_papers_18_genes_and_mlp_evolves_all_180():
    """§5 and docs/extending.md: 2·9 genes per group for reservoirs, 9·9 + 9·9 + 2·9 = 180 for mlp."""
    assert draw_networks("reservoir", generator(1), 2).genome_length == 36
    mlp = draw_networks("mlp", generator(1), 2)
    assert mlp.genome_length == 360 and mlp.fixed == {}


def test_mlp_forward_uses_its_genome_as_the_three_layers_row_major():
    """mlp block of group k: W_1 (H × 9), W_2 (H × H), W_out (2 × H), each row-major, in that order."""
    net = draw_networks("mlp", generator(1), 1, 2)
    genome = generator(2).uniform(-1, 1, net.genome_length)
    w1, w2, wo = genome[:18].reshape(2, 9), genome[18:22].reshape(2, 2), genome[22:].reshape(2, 2)
    s = generator(3).uniform(-1, 1, 9)
    want = np.tanh(wo @ np.maximum(0, w2 @ np.maximum(0, w1 @ s)))
    got = net.forward(net.weights(genome), s[None], np.array([0]))[0]
    np.testing.assert_allclose(got, want, atol=1e-14)


@njit(cache=False)
def _linear_act(arrays, e, inputs, network, out, work):
    (w,) = arrays
    for i in range(inputs.shape[0]):
        k = network[i]
        for o in range(2):
            s = 0.0
            for b in range(inputs.shape[1]):
                s += w[e, k, o, b] * inputs[i, b]
            out[i, o] = math.tanh(s)


@njit(cache=False)
def _linear_work(hidden):
    return np.empty(1)


def _linear_forward(fixed, weights, hidden, inputs, network):
    w = weights.reshape(len(weights), 2, 9)
    return np.tanh(np.einsum("nij,nj->ni", w[network], inputs))


LINEAR = ControllerKind(
    name="linear-test",
    summary="tanh(W · s), 18 genes per group (a plugin written in a test)",
    genes=lambda hidden: 18,
    fixed=lambda k, hidden: {},
    draw=lambda rng, k, hidden: {},
    forward=_linear_forward,
    kernel_arrays=lambda fixed, weights, hidden: (weights.reshape(*weights.shape[:2], 2, 9),),
    act=_linear_act,
    work=_linear_work,
)


@pytest.fixture
def linear_kind():
    controllers.register(LINEAR)
    yield LINEAR
    del controllers.KINDS[LINEAR.name]


def test_a_controller_kind_defined_outside_hetswarm_runs_through_the_same_checks(linear_kind):
    """A plugin kind is one ControllerKind: registered, it runs in the kernel and the reference alike."""
    _check_kind_against_reference(linear_kind.name)
    with pytest.raises(hs.UserError, match="already registered"):
        controllers.register(LINEAR)


# the fitness functions of the §6 means alone, and one reading a statistic (each statistic against
# its reference, and every task's fitness of them: tests/test_statistics.py)
@pytest.mark.parametrize("name", [n for n, f in FITNESS.items() if not f.statistics] + ["coverage"])
def test_every_registered_fitness_agrees_between_kernel_and_reference(name):
    """§6: a fitness is a function of the episode means (and of the statistics it reads), the same on both engines."""
    task = SHORT.replace(fitness=name)
    networks = hs.draw_reservoirs(generator(1), 2)
    seeds = [seed_sequence(8, e) for e in range(3)]
    fast = hs.run_batch(task, networks, _genomes(networks, 3), seeds)
    ref = hs.run_batch(task, networks, _genomes(networks, 3), seeds, engine="reference")
    np.testing.assert_allclose(fast.fitness, ref.fitness, atol=1e-9)
    np.testing.assert_allclose(fast.group_fitness, ref.group_fitness, atol=1e-9)
    swarm, group = fitness_function(name).of(
        EpisodeMeans(fast.light * 255, fast.order, fast.group_light * 255, fast.group_order, fast.statistics)
    )
    np.testing.assert_allclose(swarm, fast.fitness, rtol=1e-12)


def test_light_is_the_papers_fitness_and_flocking_is_the_mean_order():
    """§6: light = mean l_t / 255 (the default); flocking = mean Φ_t; the metrics don't change with it."""
    networks = hs.draw_reservoirs(generator(1), 2)
    seeds = [seed_sequence(8, e) for e in range(4)]
    genomes = _genomes(networks, 4)
    light = hs.run_batch(SHORT, networks, genomes, seeds)
    flock = hs.run_batch(SHORT.replace(fitness="flocking"), networks, genomes, seeds)
    assert light.fitness.tobytes() == light.light.tobytes()
    assert flock.fitness.tobytes() == light.order.tobytes()
    np.testing.assert_array_equal(flock.group_fitness, light.group_order)
    assert flock.light.tobytes() == light.light.tobytes() and flock.order.tobytes() == light.order.tobytes()


@pytest.mark.parametrize(
    "make, message",
    [
        (lambda: hs.Task(controller="lstm"), "unknown controller kind 'lstm'; valid: reservoir, mlp"),
        (lambda: hs.Task(fitness="speed"), "unknown fitness 'speed'; valid: light, flocking"),
        (lambda: draw_networks("lstm", generator(1), 2), "valid: reservoir, mlp"),
        (
            lambda: hs.run_batch(
                SHORT.replace(controller="mlp"), hs.draw_reservoirs(generator(1), 2), np.zeros(36), [1]
            ),
            "the task's controller is 'mlp' but the networks are 'reservoir'",
        ),
        (lambda: Networks("mlp", 2, 9, {"w1": np.zeros((2, 9, 9))}), "mlp networks need the fixed arrays none"),
        (
            lambda: Networks("reservoir", 2, 9, {"w1": np.zeros((2, 9, 9)), "w2": np.zeros((2, 9, 8))}),
            "w2 must have shape",
        ),
    ],
)
def test_unknown_names_and_mismatched_networks_are_one_clear_error(make, message):
    with pytest.raises(hs.UserError, match=message.replace("(", r"\(").replace(")", r"\)")):
        make()


@pytest.mark.parametrize(
    "argv, message",
    [
        (
            ["simulate", "--controller", "lstm", "--duration", "1"],
            "unknown controller kind 'lstm'; valid: reservoir, mlp",
        ),
        (["simulate", "--fitness", "speed", "--duration", "1"], "unknown fitness 'speed'; valid: light, flocking"),
        (["evolve", "--preset", "smoke", "--controller", "lstm"], "valid: reservoir, mlp"),
        (["evolve", "--preset", "smoke", "--fitness", "speed"], "valid: light, flocking"),
    ],
)
def test_the_cli_refuses_unknown_names_with_exit_2_and_the_valid_ones(capsys, tmp_path, monkeypatch, argv, message):
    monkeypatch.chdir(tmp_path)
    code, out, err = run_cli(capsys, *argv)
    assert code == 2 and message in err and "Traceback" not in err
    assert list(tmp_path.iterdir()) == []


def test_simulate_runs_every_kind_and_fitness_and_says_which(capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    code, out, err = run_cli(
        capsys, "simulate", "--controller", "mlp", "--fitness", "flocking", "--duration", "2", "--reps", "2", "--json"
    )
    data = json.loads(out)
    assert code == 0 and data["controller"] == "mlp" and data["fitness_name"] == "flocking"
    assert data["fitness"] == data["order"]
    code, out, err = run_cli(capsys, "simulate", "--fitness", "flocking", "--duration", "2")
    assert code == 0 and out.startswith("fitness: flocking\n")


# ---- one Task ------------------------------------------------------------------------------

_tasks = st.builds(
    lambda n, share, r, steps, fit, kind, radius, substeps: hs.Task(
        arena="banana",
        n_robots=n,
        counts=(n - int(n * share), int(n * share)),
        r_dist=r,
        duration=steps / 10,
        fitness=fit,
        controller=kind,
        robot=hs.RobotParams(radius=radius, substeps=substeps),
    ),
    st.integers(1, 60),
    st.floats(0, 1),
    st.floats(0, 2),
    st.integers(1, 10_000),
    st.sampled_from(list(FITNESS)),
    st.sampled_from(list(KINDS)),
    st.floats(0.01, 0.2),
    st.integers(1, 5),
)


@given(_tasks)
@settings(max_examples=50, deadline=None)
def test_a_task_survives_its_dict_form_and_json(task):
    """Task.to_dict is the form TOML/JSON files and Dask carry: the same Task comes back."""
    assert hs.Task.from_dict(json.loads(json.dumps(task.to_dict()))) == task


@pytest.mark.parametrize(
    "data, message",
    [
        ({"arena": 3}, "task 'arena' has the wrong type"),
        ({"n_robots": 2.0}, "task 'n_robots' has the wrong type"),
        ({"counts": [10.0, 10]}, "must be a list of integers"),
        ({"colour": "red"}, "unknown task setting 'colour'"),
        ({"robot": {"wings": 2}}, "unknown robot parameter 'wings'"),
        ({"robot": {"substeps": 2.5}}, "robot parameter 'substeps' has the wrong type"),
        ({"robot": {"radius": True}}, "robot parameter 'radius' has the wrong type"),
        ({"fitness": "speed"}, "unknown fitness 'speed'"),
        ([1, 2], "a task must be a table"),
    ],
)
def test_a_bad_task_dict_is_one_error_naming_the_setting(data, message):
    with pytest.raises(hs.UserError, match=message):
        hs.Task.from_dict(data)


def test_old_task_dicts_without_fitness_controller_and_robot_read_as_the_papers():
    old = {"arena": "circle", "n_robots": 20, "counts": [10, 10], "r_dist": 1.0, "duration": 600.0}
    assert hs.Task.from_dict(old) == hs.Task()


def _toml(tmp_path, body: str):
    path = tmp_path / "my.toml"
    path.write_text('name = "mine"\nruns = 1\n' + body)
    return path


def test_robot_parameters_are_settable_from_toml_and_reach_the_task(tmp_path):
    """§3 constants from [robot]; the rest keep their defaults."""
    config = load_config(_toml(tmp_path, "[robot]\nradius = 0.06\nsubsteps = 3\n"))
    robot = config.to_task().robot
    assert robot.radius == 0.06 and robot.substeps == 3 and robot.axle == hs.RobotParams().axle


@pytest.mark.parametrize(
    "body, message",
    [
        ("[robot]\nradius = -0.1\n", "robot parameter radius must be > 0"),
        ("[robot]\nsubsteps = 2.5\n", "robot.substeps"),
        ("[robot]\nwheels = 3\n", "unknown key 'robot.wheels'"),
        ("[robot]\nsubsteps = 100000\n", "substeps must be within"),
        ("[robot]\ncontrol_dt = 0.7\n", "not a multiple of the control period"),
        ('[controller]\nkind = "lstm"\n', "unknown controller kind 'lstm'; valid: reservoir, mlp"),
        ('[task]\nfitness = "speed"\n', "unknown fitness 'speed'; valid: light, flocking"),
    ],
)
def test_bad_robot_controller_and_fitness_settings_exit_2(capsys, tmp_path, monkeypatch, body, message):
    monkeypatch.chdir(tmp_path)
    tiny = "[optimiser]\npopsize = 2\ngenerations = 1\nreps = 1\n"  # a regression would not run for minutes
    code, out, err = run_cli(capsys, "evolve", str(_toml(tmp_path, tiny + body)))
    assert code == 2 and message in err and "Traceback" not in err
    assert not (tmp_path / "runs").exists()


def test_robot_parameters_change_the_episode():
    networks = hs.draw_reservoirs(generator(1), 2)
    genomes, seeds = _genomes(networks, 2), [1, 2]
    base = hs.run_batch(SHORT, networks, genomes, seeds)
    slow = hs.run_batch(SHORT.replace(robot=hs.RobotParams(wheel_max=0.01)), networks, genomes, seeds)
    assert not np.array_equal(base.order, slow.order)


# ---- the whole path with another controller and fitness -----------------------------------

MLP_FLOCKING = """
[task]
n_robots = 10
counts = [5, 5]
duration = 5.0
fitness = "flocking"

[controller]
kind = "mlp"
n_groups = 2
hidden = 4

[optimiser]
popsize = 4
generations = 3
reps = 1
"""


@pytest.mark.slow
def test_mlp_with_flocking_evolves_validates_and_is_named(capsys, tmp_path, monkeypatch):
    """`[controller] kind = "mlp"` and `[task] fitness = "flocking"` evolve and validate like the
    paper's path, and the run directory, the validation tables and the report name them (resume after
    a kill: tests/test_evolve_resume.py, for every kind and fitness)."""
    monkeypatch.chdir(tmp_path)
    assert run_cli(capsys, "evolve", str(_toml(tmp_path, MLP_FLOCKING)), "--out", "mine", "-q")[0] == 0
    history = np.load(tmp_path / "mine/runs/run_000/history.npz")
    assert history["genomes"].shape == (3, 4, 2 * (4 * 9 + 4 * 4 + 2 * 4))
    best = SavedController.load(tmp_path / "mine/best.json")
    assert best.networks.kind == "mlp" and best.task.fitness == "flocking" and best.networks.fixed == {}
    assert list(np.load(tmp_path / "mine/runs/run_000/reservoirs.npz").files) == []
    # the best's recorded fitness is what the simulator gives it again (its median over 1 repetition)
    code, out, err = run_cli(
        capsys, "validate", "mine", "--reps", "2", "--duration", "5", "--only", "ratios", "--out", "mine/validation"
    )
    assert code == 0, err
    rows = (tmp_path / "mine/validation/ratios/episodes.csv").read_text().splitlines()
    assert "fitness_name" in rows[0] and all(",flocking," in r for r in rows[1:])
    manifest = json.loads((tmp_path / "mine/validation/manifest.json").read_text())
    assert manifest["training"]["controller"] == "mlp" and manifest["training"]["fitness"] == "flocking"
    code, out, err = run_cli(capsys, "report", "mine")
    assert code == 0, err
    assert "Controller kind `mlp`, fitness `flocking`" in (tmp_path / "mine/report.md").read_text()


# ---- the kernel of each kind, and its cache -------------------------------------------------

# benchmarks/mutation.py runs the model's tests as plain Python (NUMBA_DISABLE_JIT=1): no cache then
compiled = pytest.mark.skipif(numba.config.DISABLE_JIT, reason="numba's JIT is off: nothing is compiled or cached")

CACHE_PROBE = """
import numpy as np, hetswarm as hs
from hetswarm.sim.kernel import kernel_for
for kind in hs.KINDS:
    net = hs.draw_networks(kind, np.random.default_rng(1), 2)
    hs.run_batch(hs.Task(n_robots=4, counts=(2, 2), duration=0.3, controller=kind), net, np.zeros(net.genome_length), [1])
    print(kind, sum(kernel_for(net.spec).laned.stats.cache_hits.values()))  # 4 robots: the laned path
"""


@pytest.mark.slow
@compiled
def test_every_packaged_kinds_kernel_is_loaded_from_the_cache_by_the_next_process(tmp_path):
    """A fresh process loads each kind's compiled kernel instead of compiling it again (≈ 8 s each)."""
    import os
    import subprocess
    import sys

    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "cache")}
    runs = [
        subprocess.run([sys.executable, "-c", CACHE_PROBE], capture_output=True, text=True, env=env, timeout=300)
        for _ in range(2)
    ]
    assert all(r.returncode == 0 for r in runs), runs[-1].stderr
    first, second = (dict(line.split() for line in r.stdout.splitlines()) for r in runs)
    assert set(second) == set(KINDS) and all(first[k] == "0" for k in KINDS) and all(second[k] == "1" for k in KINDS)


def test_the_kernel_cache_is_stamped_with_every_source_compiled_into_it(tmp_path, monkeypatch):
    """numba stamps a cache with one source file; the kernel's stamp covers the kinds' act steps too,
    so an edited controller module recompiles the kernel instead of running the old network."""
    from hetswarm.sim import kernel

    names = {p.name for p in kernel._SOURCES}
    assert {"kernel.py", "sensors.py", "reservoir.py", "mlp.py", "base.py", "__init__.py"} <= names
    files = [tmp_path / "a.py", tmp_path / "b.py"]
    for f in files:
        f.write_text("x = 1\n")
    monkeypatch.setattr(kernel, "_SOURCES", tuple(files))
    before = kernel._sources_stamp()
    files[1].write_text("x = 2\n")
    assert kernel._sources_stamp() != before


@compiled
def test_a_kind_outside_the_package_runs_an_uncached_kernel(linear_kind):
    """Its source is not in the stamp, so its kernel is compiled per process, never cached."""
    from hetswarm.sim.kernel import kernel_for

    for path in ("laned", "scalar"):
        assert type(getattr(kernel_for(linear_kind), path)._cache).__name__ == "NullCache"
        assert type(getattr(kernel_for(KINDS["reservoir"]), path)._cache).__name__ == "_KernelCache"


@pytest.mark.parametrize("kind", list(KINDS))
def test_the_dask_unit_of_work_gives_the_local_numbers_for_every_kind_fitness_and_robot(kind):
    """§9: Dask workers get the task and the networks as plain values (`to_dict`); the numbers are
    those of the local evaluator, bit for bit, with another fitness and robot constants too."""
    from hetswarm.evolve.evaluate import LocalEvaluator, episode_fitness, episode_keys

    task = SHORT.replace(controller=kind, fitness="flocking", robot=hs.RobotParams(wheel_max=0.1, substeps=3))
    networks = draw_networks(kind, generator(6), 2, 4)
    genomes = _genomes(networks, 6)
    keys = episode_keys(0, 1, 3, 2)
    local = LocalEvaluator().evaluate(task, networks, genomes, 9, keys, "test")
    shipped = episode_fitness(task.to_dict(), networks.to_dict(), genomes, 9, keys)
    assert local.tobytes() == shipped.tobytes()


def test_a_runs_networks_cannot_be_changed_after_they_are_drawn():
    """§5: the fixed arrays are drawn once per run; neither the mapping nor the arrays can be changed."""
    networks = hs.draw_reservoirs(generator(1), 2)
    with pytest.raises(TypeError):
        networks.fixed["w1"] = np.zeros((2, 9, 9))
    with pytest.raises(ValueError, match="read-only"):
        networks.fixed["w1"][0, 0, 0] = 1.0
    mine = np.zeros((1, 9, 9))
    hs.Reservoirs(mine, np.zeros((1, 9, 9)))
    mine[0, 0, 0] = 1.0  # the caller's array stays the caller's


@pytest.mark.parametrize(
    "make, message",
    [
        (lambda: hs.draw_reservoirs(generator(1), 2).weights(np.zeros((2, 18))), "flat list of 36 numbers"),
        (lambda: hs.RobotParams(control_dt=1e-6), "control_dt must be ≥ 0.001"),
        (
            lambda: SavedController(np.zeros(36), hs.draw_reservoirs(generator(1), 2), task={"arena": "circle"}),
            "needs Networks and a Task",
        ),
    ],
)
def test_misuses_of_the_api_are_one_clear_error(make, message):
    with pytest.raises(hs.UserError, match=message):
        make()


def test_a_kinds_kernel_is_built_once_and_again_for_a_new_kind_of_the_same_name(linear_kind):
    """kernel_for keeps one kernel per kind; a kind registered anew under the name gets its own."""
    from hetswarm.sim.kernel import kernel_for

    first = kernel_for(linear_kind)
    assert kernel_for(linear_kind) is first
    python = getattr(_linear_act, "py_func", _linear_act)  # (a plain function when numba's JIT is off)
    other = types.FunctionType(python.__code__, python.__globals__, "other_act")
    again = dataclasses.replace(linear_kind, act=njit(cache=False)(other))
    assert kernel_for(again) is not first


def test_the_state_at_the_spawn_has_one_row_per_episode_whatever_n_and_k():
    """The kernel's State (§5, §6): positions, headings, each robot's own group, zero sums; E ≠ N ≠ K."""
    from hetswarm.sim.kernel import spawned_state

    pos0, head0 = generator(1).uniform(0, 30, (5, 3, 2)), generator(2).uniform(-3, 3, (5, 3))
    st = spawned_state(pos0, head0, np.array([0, 1, 1]), 2)
    assert np.array_equal(st.x, pos0[:, :, 0]) and np.array_equal(st.y, pos0[:, :, 1]) and np.array_equal(st.h, head0)
    assert st.network.tolist() == [[0, 1, 1]] * 5
    assert st.acc.shape == (5, 2) and st.g_acc.shape == (5, 2, 2) and st.g_steps.shape == (5, 2)
    assert not (st.acc.any() or st.g_acc.any() or st.g_steps.any())
    pos0[0, 0, 0] = -1.0
    assert st.x[0, 0] != -1.0  # the state is the kernel's own copy
