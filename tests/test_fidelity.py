"""The paper's model or the released code's, aspect by aspect (SPEC §11, docs/fidelity.md): each
released aspect against a hand-computed case, the model names, and the settings they decide."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import hetswarm as hs
from conftest import run_cli
from hetswarm.config import load_config
from hetswarm.errors import UserError
from hetswarm.model.arenas import arena_from_array
from hetswarm.model.controllers import KINDS, draw_networks
from hetswarm.model.controllers.released import act, work
from hetswarm.model.fidelity import ASPECTS, RELEASED_P_GREEN, RELEASED_THRESHOLDS, Model
from hetswarm.model.regulator import regulator_preset
from hetswarm.model.robot import RobotParams, wheel_commands
from hetswarm.model.spawn import (
    MIN_GAP,
    check_whole_set,
    expected_redraws,
    place_whole_set,
    place_whole_set_reference,
    spawn,
    spawn_box_side,
)
from hetswarm.seeds import generator
from hetswarm.sim.batch import run_batch, simulate_states
from hetswarm.sim.kernel import sense


# ---- model names ----------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "text, released",
    [
        ("paper", set()),
        ("released", set(ASPECTS)),
        ("paper+network+spawn", {"network", "spawn"}),
        ("paper+spawn+network", {"network", "spawn"}),
        ("released-network", set(ASPECTS) - {"network"}),
        (" paper+light_cell ", {"light_cell"}),
    ],
)
def test_model_names_parse_to_their_aspects(text, released):
    """§11: a model is the paper with named aspects switched, or the released code with some back."""
    assert Model.parse(text).released == released


@settings(max_examples=40, deadline=None)
@given(st.sets(st.sampled_from(ASPECTS)))
def test_every_set_of_aspects_has_one_canonical_name_that_reads_back(aspects):
    model = Model(frozenset(aspects))
    assert Model.parse(model.name) == model
    assert Model.parse(model.name).name == model.name


@pytest.mark.parametrize(
    "text, message",
    [
        ("bogus", "unknown model 'bogus'"),
        ("paper+foo", "unknown aspect 'foo'"),
        ("paper+spawn+spawn", "an aspect named twice"),
        ("released-", "unknown aspect ''"),
        (3, "a model must be a name"),
    ],
)
def test_bad_model_names_are_one_error_listing_the_aspects(text, message):
    with pytest.raises(UserError, match=message):
        Model.parse(text)


def test_with_model_sets_what_each_aspect_decides_and_back():
    paper = hs.Task(duration=10.0)
    released = paper.with_model("released")
    assert released.model == "released" and released.controller == "released"
    assert released.robot.wheel_max == 0.147 and released.robot.empty_distance == 2.0
    assert released.with_model("paper") == paper
    # a custom constant of an aspect the two models share is kept
    custom = paper.replace(robot=RobotParams(wheel_max=0.2))
    assert custom.with_model("paper+spawn").robot.wheel_max == 0.2
    assert custom.with_model("paper+wheels").robot.wheel_max == 0.147


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"model": "paper+wheels"}, "wheel_max = 0.147"),
        ({"model": "paper+empty_quadrant"}, "empty_distance = 2"),
        ({"model": "paper+network"}, "controller is 'reservoir'"),
        ({"model": "paper+spawn", "n_robots": 50, "counts": (25, 25)}, "cannot place 50 robots"),
    ],
)
def test_a_task_must_hold_the_settings_its_model_decides(kwargs, message):
    with pytest.raises(UserError, match=message):
        hs.Task(duration=10.0, **kwargs)


def test_old_task_dicts_read_as_the_paper_model_and_the_model_round_trips():
    old = hs.Task().to_dict()
    del old["model"]
    assert hs.Task.from_dict(old).model == "paper"
    task = hs.Task(duration=10.0).with_model("paper+network+light_cell")
    assert hs.Task.from_dict(task.to_dict()) == task


# ---- network ---------------------------------------------------------------------------------------
def _one_unit_networks(w_h_row, w_out):
    """Released networks with one hidden unit: W_h (1, 1, 9), genome W_out (2 × 1)."""
    networks = hs.Networks("released", 1, 1, {"w_h": np.array([[w_h_row]], dtype=float)})
    return networks, networks.weights(np.asarray(w_out, dtype=float))


def test_released_network_forward_pass_by_hand():
    """fidelity `network`: h = softplus(W_h·s), o = logistic(W_out·h), (v, w) = (o₀, 2 o₁ − 1).

    W_h = (1, 0, …), s₀ = 0 → h = ln 2; W_out = (2, −1) → o₀ = 1/(1 + e^{−2 ln 2}) = 0.8,
    o₁ = 1/(1 + e^{ln 2}) = 1/3, w = −1/3. The second robot: s₀ = ln(e − 1) → h = 1,
    o₀ = logistic(2), w = 2·logistic(−1) − 1 = −tanh(1/2).
    """
    row = [1.0] + [0.0] * 8
    networks, weights = _one_unit_networks(row, [2.0, -1.0])
    inputs = np.zeros((2, 9))
    inputs[1, 0] = math.log(math.e - 1.0)
    expected = np.array([[0.8, -1.0 / 3.0], [1.0 / (1.0 + math.exp(-2.0)), -math.tanh(0.5)]])
    np.testing.assert_allclose(networks.forward(weights, inputs, np.zeros(2, dtype=np.int64)), expected, rtol=1e-14)
    # the kernel's numba step gives the same numbers
    out = np.empty((2, 2))
    act(networks.kernel_arrays(weights[None].copy()), 0, inputs, np.zeros(2, dtype=np.int64), out, work(1))
    np.testing.assert_allclose(out, expected, rtol=1e-14)


def test_released_robots_never_reverse():
    """fidelity `network`: v = o₀ ∈ (0, 1), so u = 0.025 + 0.1 v > 0 for any genome and input."""
    networks = draw_networks("released", generator(3), 2)
    rng = generator(4)
    for _ in range(20):
        weights = networks.weights(rng.uniform(-50, 50, networks.genome_length))
        inputs = rng.uniform(-1.0, 1.0, (30, 9))
        out = networks.forward(weights, inputs, rng.integers(0, 2, 30))
        u, _ = wheel_commands(out, RobotParams(wheel_max=0.147))
        assert np.all(out[:, 0] >= 0.0) and np.all(out[:, 0] <= 1.0) and np.all(np.abs(out[:, 1]) <= 1.0)
        assert np.all(u >= 0.0)
    assert "released" in KINDS and networks.genome_length == 36  # 18 genes per group, as the paper's


# ---- light_cell ------------------------------------------------------------------------------------
LIGHT_CASES = [
    # (x, y), floor (§1), ceil (released)
    ((0.5, 0.5), 1.0, 12.0),  # inside a cell: floor (0, 0); ceil (1, 1)
    ((1.0, 2.0), 22.0, 22.0),  # on a cell boundary both give the same index
    ((1.0001, 0.2), 2.0, 13.0),  # just past a boundary: ceil moves on
    ((2.5, 1.5), 13.0, 21.0),  # ceil column 3 is outside the 3 columns: replaced by 0
    ((-5.0, -5.0), 0.0, 1.0),  # outside: 0 for the paper, the map's cell (0, 0) for the released code
    ((40.0, 1.2), 0.0, 21.0),
]


@pytest.mark.parametrize("point, floor, ceil", LIGHT_CASES)
def test_light_cell_lookup_by_hand(point, floor, ceil):
    """fidelity `light_cell`: index ceil(x / cell) per axis, an index outside 0 … n−1 replaced by 0;
    §1: floor, and light 0 outside. Grid value = 1 + 10·row + column, cell 1 m."""
    grid = 1.0 + 10.0 * np.arange(3)[:, None] + np.arange(3)[None, :]
    field = arena_from_array(grid, 3.0)
    assert field.light([point]) == [floor]
    assert field.light([point], ceil=True) == [ceil]
    # the kernel's lookup agrees with the reference's
    pos = np.array([point, (1.5, 1.5)])
    for flag, value in ((False, floor), (True, ceil)):
        _, light, _ = sense(pos, np.zeros(2), field, RobotParams(), light_ceil=flag)
        assert light[0] == value


# ---- wheels and empty quadrant -------------------------------------------------------------------
def test_released_wheels_and_empty_quadrant_by_hand():
    """fidelity `wheels`: ±0.147 m/s; `empty_quadrant`: a lone robot reads 2.0 − 1 = 1.0 (paper 1.01)."""
    out = np.array([[1.0, 1.0]])  # u = 0.125, ω = 0.628: the right wheel wants 0.125 + 0.0267 m/s
    for task, right in ((hs.Task(), 0.14), (hs.Task().with_model("paper+wheels"), 0.147)):
        u, omega = wheel_commands(out, task.robot)
        left = 0.125 - 0.628 * 0.085 / 2
        assert u[0] == pytest.approx((left + right) / 2) and omega[0] == pytest.approx((right - left) / 0.085)
    for task, reads in ((hs.Task(), 1.01), (hs.Task().with_model("paper+empty_quadrant"), 1.0)):
        inputs, _, _ = sense(np.array([[15.0, 15.0]]), np.zeros(1), task.field, task.robot)
        assert inputs[0, :4] == pytest.approx([reads] * 4)


# ---- spawn ---------------------------------------------------------------------------------------
def test_whole_set_spawn_keeps_every_pair_apart_and_stays_in_the_box():
    """fidelity `spawn`: all N positions in the 3 m box, no pair closer than 0.4 m, headings 6.28·U."""
    field = hs.arena("circle")
    for seed in range(12):
        pos, head = spawn(field, 20, 1.0, generator(seed), whole_set=True)
        d = np.hypot(*(pos[:, None, :] - pos[None, :, :]).transpose(2, 0, 1))
        np.fill_diagonal(d, np.inf)
        assert d.min() >= MIN_GAP
        assert np.ptp(pos, axis=0).max() <= spawn_box_side(20)
        assert np.all((head >= -math.pi) & (head < math.pi))


def test_whole_set_spawn_is_its_readable_reference_number_for_number():
    """The numba sampler draws the same stream as the NumPy reference: same positions, same generator state."""
    for seed in range(5):
        a, b = generator(seed), generator(seed)
        np.testing.assert_array_equal(
            place_whole_set(a, np.array([15.0, 3.0]), 12), place_whole_set_reference(b, np.array([15.0, 3.0]), 12)
        )
        assert a.random() == b.random()


def test_whole_set_spawn_minimum_distance_by_hand():
    """Two robots in the box: a set is kept only when they are ≥ 0.4 m apart, so with a generator
    whose first two points are 0.1 m apart the first set is redrawn."""
    side = spawn_box_side(2)

    class Scripted:
        """A generator that replays given U[0, 1) numbers (the reference takes any with .random())."""

        def __init__(self, values):
            self.values = list(values)

        def random(self):
            return self.values.pop(0)

    too_close = [0.5, 0.5, 0.5 + 0.1 / side, 0.5]
    apart = [0.1, 0.1, 0.9, 0.9]
    pos = place_whole_set_reference(Scripted(too_close + apart), np.zeros(2), 2)
    np.testing.assert_allclose(pos, [[-side / 2 + 0.1 * side] * 2, [-side / 2 + 0.9 * side] * 2])


def test_a_hopeless_whole_set_spawn_is_refused_not_a_hang(capsys):
    """N = 50 in its 4.7 m box would need ≈ 1e13 whole-set redraws: one clear error instead."""
    assert expected_redraws(10) < 100 and 1e4 < expected_redraws(20) < 1e6
    with pytest.raises(UserError, match="cannot place 50 robots"):
        check_whole_set(50)
    code, _, err = run_cli(capsys, "simulate", "--model", "paper+spawn", "-n", "50")
    assert code == 2 and err.count("error:") == 1 and "cannot place 50 robots" in err


# ---- regulator -----------------------------------------------------------------------------------
def test_released_regulator_redraws_at_every_control_period():
    """fidelity `regulator`: 10 re-draws in a 1 s episode (the paper's 5 s period: 1). Draws chosen
    so that robot i expresses group 0 at update t exactly when t + i is even."""
    task = hs.Task(n_robots=4, counts=(2, 2), duration=1.0)
    networks = draw_networks("reservoir", generator(0), 2)
    genome = generator(1).uniform(-1, 1, networks.genome_length)
    pos0, head0 = spawn(task.field, 4, 1.0, generator(2))
    parity = (np.arange(10)[:, None] + np.arange(4)[None, :]) % 2
    draws = np.where(parity == 0, 0.0, 0.999)[None]  # 0 < P_green ≤ 1 in every band; 0.999 ≥ 0.75 there
    released = regulator_preset("released")
    assert released.thresholds == RELEASED_THRESHOLDS and released.p_green == RELEASED_P_GREEN
    reg = hs.Regulator(RELEASED_THRESHOLDS, (0.5,) * 5, period=0.1)
    for engine in ("kernel", "reference"):
        result = simulate_states(
            task, networks, genome, pos0[None], head0[None], regulator=reg, draws=draws, trace=True, engine=engine
        )
        network = result.trace["network"][0, 1:]  # frame t + 1: the network expressed during period t
        np.testing.assert_array_equal(network, parity)
        assert (np.diff(network, axis=0) != 0).all()  # every robot switched at each of the 9 later re-draws
    assert reg.period_steps(task.robot.control_dt) == 1


def test_validation_under_the_released_regulator_redraws_every_period_with_the_released_preset(tmp_path):
    from hetswarm.controller import SavedController
    from hetswarm.experiments.validate import Validation

    task = hs.Task(duration=10.0).with_model("paper+regulator")
    networks = draw_networks("reservoir", generator(0), 2)
    ctrl = SavedController(np.zeros(networks.genome_length), networks, task=task)
    val = Validation(ctrl, tmp_path / "v", reps=2, echo=lambda _: None)
    assert val.main_label == "released"
    regs = val.regulators("adaptive")
    assert set(regs) == {"released"} and regs["released"].period == 0.1
    paper = Validation(ctrl, tmp_path / "p", reps=2, regulator="paper", model="paper", echo=lambda _: None)
    assert set(paper.regulators("adaptive")) == {"paper"} and paper.regulators("adaptive")["paper"].period == 5.0


def test_validating_under_another_network_is_refused(tmp_path):
    from hetswarm.controller import SavedController
    from hetswarm.experiments.validate import Validation

    networks = draw_networks("reservoir", generator(0), 2)
    ctrl = SavedController(np.zeros(networks.genome_length), networks, task=hs.Task(duration=10.0))
    with pytest.raises(UserError, match="keep the network aspect"):
        Validation(ctrl, tmp_path / "v", reps=2, model="released", echo=lambda _: None)
    ok = Validation(ctrl, tmp_path / "w", reps=2, model="released-network", echo=lambda _: None)
    assert ok.training.robot.wheel_max == 0.147 and ok.training.controller == "reservoir"


def test_the_validation_places_a_swarm_the_released_spawn_cannot_the_papers_way(tmp_path):
    from hetswarm.controller import SavedController
    from hetswarm.experiments.registry import EXPERIMENTS
    from hetswarm.experiments.validate import Validation

    task = hs.Task(duration=10.0).with_model("paper+spawn")
    networks = draw_networks("reservoir", generator(0), 2)
    ctrl = SavedController(np.zeros(networks.genome_length), networks, task=task)
    val = Validation(ctrl, tmp_path / "v", reps=2, regulator="paper", echo=lambda _: None)
    tasks = {c.n_robots: val._task(c) for c in EXPERIMENTS["scalability"].conditions(val.training, {})}
    assert tasks[10].model == tasks[20].model == "paper+spawn" and tasks[50].model == "paper"


# ---- whole episodes and the config --------------------------------------------------------------
@pytest.mark.parametrize("aspect", [a for a in ASPECTS if a != "regulator"])
def test_each_training_aspect_changes_the_episode(aspect):
    """Every aspect that acts in training moves the numbers (the regulator acts in validation only)."""
    seeds = [1, 2]
    paper = hs.Task(duration=20.0)
    switched = paper.with_model(Model(frozenset({aspect})))
    results = []
    for task in (paper, switched):
        networks = draw_networks(task.controller, generator(5), 2)
        results.append(run_batch(task, networks, generator(6).uniform(-2, 2, networks.genome_length), seeds))
    assert not np.array_equal(results[0].fitness, results[1].fitness) or not np.array_equal(
        results[0].order, results[1].order
    )


def test_the_model_table_of_a_config_sets_the_task_and_survives_config_toml(tmp_path):
    path = tmp_path / "exp.toml"
    path.write_text('name = "m"\n[model]\nname = "paper+spawn+network"\n[optimiser]\ngenerations = 2\n')
    config = load_config(path)
    task = config.to_task()
    assert task.model == "paper+network+spawn" and task.controller == "released" and config.genome_length == 36
    saved = tmp_path / "saved.toml"
    saved.write_text(config.to_toml())
    again = load_config(saved)
    assert again.to_task() == task
    from hetswarm.config import differences

    assert differences(config, again) == []


@pytest.mark.parametrize(
    "body, message",
    [
        ('[model]\nname = "released"\n[controller]\nkind = "mlp"\n', "controller kind 'released'"),
        ('[model]\nname = "paper+wheels"\n[robot]\nwheel_max = 0.2\n', "wheel_max = 0.147"),
        ('[model]\nname = "paper+nope"\n', "unknown aspect 'nope'"),
        ('[model]\naspects = ["spawn"]\n', "unknown key 'model.aspects'"),
    ],
)
def test_bad_model_settings_exit_2_with_one_line(capsys, tmp_path, body, message):
    path = tmp_path / "exp.toml"
    path.write_text('name = "m"\n' + body)
    code, _, err = run_cli(capsys, "evolve", str(path), "--out", str(tmp_path / "out"))
    assert code == 2 and err.count("error:") == 1 and message in err
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("dropped", [("model",), ("fitness_name", "model"), ("engine",), ("model", "engine")])
def test_episode_tables_written_before_the_model_column_read_as_the_paper_model(tmp_path, dropped):
    """Old tables lack the newer columns; they mean the paper's model, the light fitness and the
    kinematic engine (docs/physics.md)."""
    import csv

    from hetswarm.experiments.tidy import COLUMNS, read_rows

    row = dict.fromkeys(COLUMNS, "1")
    row.update(
        experiment="ratios",
        condition="c",
        arena="circle",
        counts="10:10",
        controller="fixed",
        regulator="",
        period="nan",
        episode_seed="1-2",
        fitness_name="light",
        model="paper",
        engine="kinematic",
        fitness="0.5",
        order="0.25",
        fitness_g0="0.5",
        fitness_g1="0.5",
        order_g0="0.2",
        order_g1="0.3",
    )
    kept = [c for c in COLUMNS if c not in dropped]
    path = tmp_path / "episodes.csv"
    with path.open("w", newline="") as f:
        writer = csv.writer(f, lineterminator="\n")
        writer.writerow(kept)
        writer.writerow([row[c] for c in kept])
    (read,) = read_rows(path)
    assert (
        read["model"] == "paper"
        and read["fitness_name"] == "light"
        and read["fitness"] == 0.5
        and read["engine"] == "kinematic"
    )


def test_released_kernel_step_matches_the_reference_across_robot_blocks():
    """The numba step goes through robots in blocks; 37 robots of 3 groups (blocks 16, 16, 5) give
    the reference's outputs."""
    from hetswarm.model.controllers.released import BLOCK

    networks = draw_networks("released", generator(8), 3)
    rng = generator(9)
    weights = networks.weights(rng.uniform(-3, 3, networks.genome_length))
    inputs = rng.uniform(-1.0, 1.0, (37, 9))
    network = rng.integers(0, 3, 37)
    out = np.empty((37, 2))
    act(networks.kernel_arrays(weights[None].copy()), 0, inputs, network, out, work(networks.hidden))
    assert 37 > 2 * BLOCK
    np.testing.assert_allclose(out, networks.forward(weights, inputs, network), rtol=1e-13, atol=1e-15)


def test_the_released_spawns_of_a_batch_are_the_same_on_one_thread_or_two():
    """§9: the whole-set spawns run one episode per thread, each from its own seed: same numbers."""
    import numba

    from hetswarm.sim.batch import initial_states

    task = hs.Task(duration=10.0).with_model("paper+spawn")
    from hetswarm.seeds import seed_sequence

    seeds = [seed_sequence(7, e) for e in range(6)]
    before = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        one = initial_states(task, seeds)
        numba.set_num_threads(min(2, numba.config.NUMBA_NUM_THREADS))
        two = initial_states(task, seeds)
    finally:
        numba.set_num_threads(before)
    np.testing.assert_array_equal(one[0], two[0])
    np.testing.assert_array_equal(one[1], two[1])


def test_a_validation_written_before_models_resumes_as_the_paper_model(tmp_path):
    """A manifest without a `model` setting (older hetswarm) means the paper's model: resumed, not refused."""
    import json

    from hetswarm import integrity
    from hetswarm.controller import SavedController
    from hetswarm.experiments.validate import Validation

    networks = draw_networks("reservoir", generator(0), 2)
    ctrl = SavedController(np.zeros(networks.genome_length), networks, task=hs.Task(duration=10.0))
    out = tmp_path / "v"
    settings = dict(reps=1, duration=1.0, regulator="paper", echo=lambda _: None)
    Validation(ctrl, out, **settings).run("retest")
    old = json.loads((out / "manifest.json").read_text())
    del old["model"]
    integrity.write_file(out, "manifest.json", json.dumps(old).encode())
    Validation(ctrl, out, **settings)  # no error: the same settings
    with pytest.raises(UserError, match="model"):
        Validation(ctrl, out, model="paper+wheels", **settings)


# ---- pinned by hand: what mutation testing found unpinned ---------------------------------------
def test_the_released_constants_are_the_released_codes():
    """utils/Controllers.py adaptiveNNController and utils/Simulate_swarm_population.py, copied by hand."""
    assert RELEASED_THRESHOLDS == (229.14699, 178.0845, 127.02098, 75.957306)
    assert RELEASED_P_GREEN == (1.0, 0.75, 0.75, 0.5, 0.5)
    field = hs.arena("circle")
    pos, head = spawn(field, 6, 1.0, generator(3), whole_set=True)
    rng = generator(3)
    centre = field.spawn_centre(rng, 1.0)
    np.testing.assert_array_equal(pos, place_whole_set_reference(rng, centre, 6))
    np.testing.assert_array_equal(head, hs.model.arenas.wrap(6.28 * rng.random(6)))


def test_released_reservoirs_are_uniform_on_minus_1_1_from_the_runs_generator():
    networks = draw_networks("released", generator(4), 2)
    expected = generator(4).uniform(-1.0, 1.0, size=(2, 9, 9))
    np.testing.assert_array_equal(networks.fixed["w_h"], expected)
    w = draw_networks("released", generator(5), 8).fixed["w_h"]
    assert -1.0 <= w.min() < -0.9 and 0.9 < w.max() <= 1.0


def test_model_names_at_their_edges():
    three = Model(frozenset({"network", "wheels", "empty_quadrant"}))
    assert three.name == "paper+network+wheels+empty_quadrant"  # a tie keeps the paper's form
    assert Model(frozenset(ASPECTS) - {"spawn", "wheels"}).name == "released-wheels-spawn"
    assert Model.parse("paper+spawn").follows("spawn") == "released"
    assert Model.parse("paper+spawn").follows("network") == "paper"
    with pytest.raises(UserError, match="unknown model aspect 'nope'"):
        Model.parse("paper").follows("nope")
    assert Model(frozenset({"network"})).switched("spawn").released == {"network", "spawn"}
    assert Model(frozenset({"network", "spawn"})).switched("spawn", to="paper").released == {"network"}
    with pytest.raises(UserError, match="unknown model aspect 'x'"):
        Model().switched("x", "y")
    with pytest.raises(UserError, match="unknown model aspect 'aaa'"):  # the first in sorted order
        Model(frozenset({"zzz", "aaa"}))
    with pytest.raises(UserError, match="unknown aspect 'foo'"):  # the first named
        Model.parse("paper+foo+bar")
    long = "paper+" + "x" * 194  # 200 characters: read as a name (and refused as one)
    with pytest.raises(UserError, match="unknown aspect"):
        Model.parse(long)
    with pytest.raises(UserError, match="a model must be a name"):
        Model.parse(long + "x")
    assert {Model(), Model(frozenset({"spawn"}))} == {Model(), Model.parse("paper+spawn")}  # hashable
    with pytest.raises(AttributeError):
        Model().released = frozenset({"spawn"})
