"""The experiment config (docs/evolution.md): presets, validation, overrides, TOML round trip."""

from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hetswarm import UserError
from hetswarm.config import ExperimentConfig, differences, load_config, presets


@pytest.mark.parametrize("name", presets())
def test_every_preset_loads_and_builds_its_task(name):
    """Every registered preset validates and gives a simulator Task."""
    config = load_config(name)
    assert config.name == name
    task = config.to_task()
    assert task.n_robots == config.task.n_robots and list(task.counts) == config.task.counts


def test_presets_registry_holds_paper_quick_smoke():
    assert {"paper", "quick", "smoke"} <= set(presets())


def test_paper_preset_is_specs_experiment():
    """§7: 10 runs × 100 generations × λ 30 × 3 reps, σ0 1, bounds ±5; N 20, 10:10, circle, 600 s."""
    c = load_config("paper")
    assert (c.runs, c.optimiser.generations, c.optimiser.popsize, c.optimiser.reps) == (10, 100, 30, 3)
    assert (c.optimiser.sigma0, c.optimiser.bounds) == (1.0, [-5.0, 5.0])
    assert (c.task.arena, c.task.n_robots, c.task.counts, c.task.r_dist, c.task.duration) == (
        "circle",
        20,
        [10, 10],
        1.0,
        600.0,
    )
    assert (c.controller.n_groups, c.controller.hidden) == (2, 9)
    assert c.genome_length == 36


def test_smoke_preset_is_tiny():
    c = load_config("smoke")
    assert (c.runs, c.optimiser.generations, c.optimiser.popsize, c.optimiser.reps, c.task.duration) == (
        1,
        3,
        6,
        2,
        60.0,
    )


def write(tmp_path, text: str):
    path = tmp_path / "exp.toml"
    path.write_text(text)
    return path


BASE = """
name = "mine"
seed = 3
runs = 2
[task]
n_robots = 10
counts = [5, 5]
duration = 20.0
[optimiser]
popsize = 8
generations = 4
reps = 2
"""


def test_toml_file_loads_with_defaults_for_missing_keys(tmp_path):
    c = load_config(write(tmp_path, BASE))
    assert (c.name, c.seed, c.runs, c.task.arena, c.optimiser.sigma0, c.controller.n_groups) == (
        "mine",
        3,
        2,
        "circle",
        1.0,
        2,
    )


@pytest.mark.parametrize(
    "text, key",
    [
        ("colour = 'red'\n" + BASE, "colour"),
        (BASE.replace("reps = 2", "reps = 2\nrepetitions = 3"), "optimiser.repetitions"),
        (BASE + "[robots]\nn = 3\n", "robots"),
    ],
)
def test_unknown_keys_are_errors_naming_the_key(tmp_path, text, key):
    with pytest.raises(UserError, match=f"unknown key '{key}'"):
        load_config(write(tmp_path, text))


@pytest.mark.parametrize(
    "old, new, key",
    [
        ("popsize = 8", "popsize = '8'", "optimiser.popsize"),
        ("popsize = 8", "popsize = 8.5", "optimiser.popsize"),
        ("duration = 20.0", "duration = 'long'", "task.duration"),
        ("counts = [5, 5]", "counts = 5", "task.counts"),
        ("seed = 3", "seed = true", "seed"),
    ],
)
def test_wrong_types_are_errors_naming_the_key(tmp_path, old, new, key):
    with pytest.raises(UserError, match=key.replace(".", r"\.")):
        load_config(write(tmp_path, BASE.replace(old, new)))


@pytest.mark.parametrize(
    "override, match",
    [
        ({"popsize": 1}, r"optimiser\.popsize: Input should be greater than or equal to 2"),
        ({"reps": 0}, r"optimiser\.reps: Input should be greater than or equal to 1"),
        ({"generations": 0}, r"optimiser\.generations"),
        ({"runs": 0}, r"runs"),
        ({"bounds": [5.0, -5.0]}, r"optimiser\.bounds: bounds must be \[low, high\] with finite low < high"),
        ({"bounds": [1.0, 1.0]}, r"optimiser\.bounds"),
        ({"sigma0": 0.0}, r"optimiser\.sigma0"),
        ({"counts": [3, 3]}, r"sum to 6, not to the 20 robots"),
        ({"duration": 0.05}, r"not a multiple of the control period"),
        ({"arena": "moon"}, r"unknown arena 'moon'"),
        ({"seed": -1}, r"seed"),
        ({"name": "a/b"}, r"name"),
    ],
)
def test_impossible_values_are_errors(override, match):
    """Bad input: popsize < 2, reps < 1, generations < 1, low ≥ high, counts not summing to N, …"""
    with pytest.raises(UserError, match=match):
        load_config("smoke", override)


def test_counts_must_list_n_groups_counts(tmp_path):
    text = BASE + "[controller]\nn_groups = 3\n"
    with pytest.raises(UserError, match=r"lists 2 groups but controller.n_groups is 3"):
        load_config(write(tmp_path, text))


def test_flat_and_dotted_overrides_set_single_values():
    a = load_config("smoke", {"generations": 7, "task.duration": 30.0, "seed": 5})
    assert (a.optimiser.generations, a.task.duration, a.seed) == (7, 30.0, 5)
    assert load_config("smoke", {"popsize": None}).optimiser.popsize == 6  # None = not given


def test_unknown_override_lists_the_valid_keys():
    with pytest.raises(UserError, match=r"unknown config setting 'gens'; valid: name, seed, runs, task\.arena"):
        load_config("smoke", {"gens": 3})


def test_new_group_number_splits_the_swarm_evenly():
    """§5: K sub-groups in index order; --groups 3 gives counts 7, 7, 6 for N = 20."""
    c = load_config("smoke", {"n_groups": 3})
    assert (c.controller.n_groups, c.task.counts) == (3, [7, 7, 6])
    one = load_config("smoke", {"n_groups": 1})
    assert one.task.counts == [20] and one.genome_length == 18
    assert load_config("smoke", {"counts": [5, 15]}).controller.n_groups == 2
    assert load_config("smoke", {"counts": [4, 4, 12]}).controller.n_groups == 3
    assert load_config("smoke", {"n_robots": 10}).task.counts == [5, 5]


def test_missing_file_and_bad_toml_are_user_errors(tmp_path):
    with pytest.raises(UserError, match=r"neither a preset nor an existing TOML file; built-in presets: .*paper"):
        load_config("papr")
    with pytest.raises(UserError, match=r"is not valid TOML"):
        load_config(write(tmp_path, "name = [unclosed"))


def test_resolved_toml_round_trips(tmp_path):
    c = load_config("quick", {"n_groups": 3, "seed": 11})
    path = tmp_path / "resolved.toml"
    path.write_text(c.to_toml())
    again = load_config(path)
    assert again == c and differences(c, again) == []


def test_differences_name_the_changed_keys():
    a, b = load_config("smoke"), load_config("smoke", {"generations": 4, "duration": 30.0})
    assert differences(a, b) == ["optimiser.generations: 3 → 4", "task.duration: 60.0 → 30.0"]


@settings(max_examples=30, deadline=None)
@given(
    seed=st.integers(0, 2**32),
    runs=st.integers(1, 20),
    popsize=st.integers(2, 64),
    generations=st.integers(1, 500),
    reps=st.integers(1, 9),
    counts=st.lists(st.integers(0, 10), min_size=1, max_size=4).filter(lambda c: sum(c) > 0),
    steps=st.integers(1, 6000),
)
def test_any_valid_config_round_trips_through_toml(
    tmp_path_factory, seed, runs, popsize, generations, reps, counts, steps
):
    """Property: what `to_toml` writes, `load_config` reads back as the same config."""
    c = load_config(
        "smoke",
        {
            "seed": seed,
            "runs": runs,
            "popsize": popsize,
            "generations": generations,
            "reps": reps,
            "n_robots": sum(counts),
            "counts": counts,
            "duration": steps / 10,
        },
    )
    assert isinstance(c, ExperimentConfig) and c.controller.n_groups == len(counts)
    path = tmp_path_factory.mktemp("cfg") / "c.toml"
    path.write_text(c.to_toml())
    assert load_config(path) == c
