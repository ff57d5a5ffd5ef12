"""The edges of every value a user can hand the model: fields, tasks, regulators, spawns (limits.py).

Each check is pinned at its boundary — the largest value that passes and the first that does not —
so that moving a limit or a comparison fails a test (benchmarks/mutation.md: the mutation run found them unpinned).
"""

import numpy as np
import pytest

import hetswarm as hs
from hetswarm import limits
from hetswarm.model import arenas, spawn
from hetswarm.model.task import even_counts, parse_counts

# ---------------------------------------------------------------- §2 field arrays and files


def test_a_field_of_booleans_or_integers_is_light_but_text_or_complex_is_not():
    """§2: a field holds numbers (bool, int, unsigned, float); strings, complex and objects are refused by dtype."""
    assert hs.arena_from_array(np.array([[True, False]]), 2.0).grid.tolist() == [[1.0, 0.0]]
    assert hs.arena_from_array(np.array([[3, 250]], dtype=np.uint8), 2.0).grid.tolist() == [[3.0, 250.0]]
    for bad in (np.array([["1", "2"]]), np.array([[1 + 0j, 2]]), np.array([[1.0, 2.0]], dtype=object)):
        with pytest.raises(hs.UserError, match="light values"):
            hs.arena_from_array(bad, 2.0)


@pytest.mark.parametrize("values", [[[1.0, 2.0], [3.0]], [[1.0, {}]], [[10**400, 1.0]]])
def test_a_field_that_is_not_a_table_of_numbers_is_one_user_error(values):
    """§2: ragged rows (ValueError), a dict (TypeError) or an int beyond float range (OverflowError)."""
    with pytest.raises(hs.UserError, match="2-D array of numbers"):
        hs.arena_from_array(values, 2.0)


def test_a_fields_memory_is_checked_before_it_is_built(monkeypatch, tmp_path):
    """limits: a field array of R × C cells needs 8·R·C bytes, checked before the grid is allocated; so is a PNG."""
    from PIL import Image

    asked = []
    monkeypatch.setattr(limits, "check_memory", lambda what, n_bytes, *a: asked.append((what, n_bytes)))
    hs.arena_from_array(np.ones((3, 5)), 5.0, name="f")
    assert asked == [("field 'f' of 3 × 5 cells", 120.0)]
    Image.fromarray(np.zeros((4, 7), dtype=np.uint8)).save(tmp_path / "g.png")
    asked.clear()
    hs.arena_from_file(tmp_path / "g.png", 7.0)
    assert asked[0] == (f"field image {str(tmp_path / 'g.png')!r} of 4 × 7 pixels", 224.0)
    asked.clear()
    hs.arena_from_array([[1.0, 2.0]], 2.0)  # a list has no shape to check ahead: numpy builds it
    assert asked == []


def test_a_field_file_that_fails_while_it_is_read_is_one_user_error(monkeypatch, tmp_path):
    """§2: an error reading the data after the header (a truncated memory map) is 'cannot read', not a traceback."""
    np.save(tmp_path / "f.npy", np.ones((2, 2)))

    def broken(values, side, name):
        raise OSError("truncated")

    monkeypatch.setattr(arenas, "arena_from_array", broken)
    with pytest.raises(hs.UserError, match="cannot read field file .*truncated"):
        hs.arena_from_file(tmp_path / "f.npy", 2.0)


def test_a_field_side_may_be_up_to_100_km():
    """limits: a field spans (0, 100 000] metres."""
    assert hs.arena_from_array(np.ones((1, 1)), limits.MAX_FIELD_SIDE).cell == limits.MAX_FIELD_SIDE
    with pytest.raises(hs.UserError, match="field side"):
        hs.arena_from_array(np.ones((1, 1)), np.nextafter(limits.MAX_FIELD_SIDE, np.inf))


# ---------------------------------------------------------------- §5, §6 tasks


def test_a_task_holds_1_to_10_000_robots_in_1_to_100_groups():
    """limits: N ∈ [1, 10 000], K ∈ [1, 100]; counts are integers (numpy integers too), never 2.5."""
    assert hs.Task(n_robots=limits.MAX_ROBOTS, counts=(limits.MAX_ROBOTS,)).n_robots == 10_000
    with pytest.raises(hs.UserError, match="number of robots") as info:
        hs.Task(n_robots=limits.MAX_ROBOTS + 1, counts=(limits.MAX_ROBOTS + 1,))
    assert limits.ROBOTS_WHY in str(info.value) and "N²" not in str(info.value)  # the grid is linear in N
    assert len(hs.Task(n_robots=100, counts=(1,) * 100).counts) == 100
    with pytest.raises(hs.UserError, match="at most 100 groups"):
        hs.Task(n_robots=101, counts=(1,) * 101)
    assert hs.Task(n_robots=3, counts=(np.int64(1), np.int32(2))).counts == (1, 2)
    with pytest.raises(hs.UserError, match="integer counts"):
        hs.Task(n_robots=3, counts=(1.5, 1.5))


def test_r_dist_and_duration_have_upper_limits_and_are_stored_as_floats():
    """limits: r_dist ∈ [0, 100], duration ∈ (0, 86 400] s; both kept as floats."""
    t = hs.Task(r_dist=limits.MAX_R_DIST, duration=limits.MAX_DURATION)
    assert (t.r_dist, t.duration, t.n_steps) == (100.0, 86_400.0, 864_000)
    assert type(hs.Task(r_dist=1, duration=600).r_dist) is float and type(hs.Task(duration=600).duration) is float
    with pytest.raises(hs.UserError, match="r_dist"):
        hs.Task(r_dist=100.000001)
    with pytest.raises(hs.UserError, match="duration"):
        hs.Task(duration=86_400.1)


def test_group_counts_parse_as_at_most_100_comma_separated_counts_of_up_to_9_digits():
    """limits: '10,10' → (10, 10); spaces are fine; signs, 10-digit counts and 101 groups are not."""
    assert parse_counts(" 10, 10 ") == (10, 10) and parse_counts("0,20") == (0, 20)
    assert parse_counts("123456789") == (123456789,) and len(parse_counts(",".join(["1"] * 100))) == 100
    for bad in ("-1,21", "+5", "1234567890", ",".join(["1"] * 101), "", "1.5"):
        with pytest.raises(hs.UserError, match="comma-separated"):
            parse_counts(bad)


def test_an_even_split_never_leaves_a_group_empty():
    """§5: N robots split evenly into K ≤ N groups; K > N is refused (counts 20,0 ask for an empty group)."""
    assert even_counts(4, 4) == (1, 1, 1, 1) and even_counts(1, 1) == (1,)
    with pytest.raises(hs.UserError, match="cannot split 3 robots evenly into 4 groups"):
        even_counts(3, 4)
    with pytest.raises(hs.UserError, match="1 robot evenly"):
        even_counts(1, 2)


# ---------------------------------------------------------------- §8.3, §8.4 regulators


def test_regulator_thresholds_lie_in_0_255_and_the_period_up_to_a_day():
    """§1, §8.3: thresholds are light values in [0, 255], both ends included; period ∈ (0, 86 400] s."""
    assert hs.Regulator((255.0, 0.0), (1.0, 0.5, 0.0)).thresholds == (255.0, 0.0)
    for bad in ((255.000001,), (-1e-9,)):
        with pytest.raises(hs.UserError, match=r"\[0, 255\]"):
            hs.Regulator(bad, (1.0, 0.0))
    assert hs.Regulator((100.0,), (1.0, 0.0), period=limits.MAX_DURATION).period == 86_400.0
    with pytest.raises(hs.UserError, match="period"):
        hs.Regulator((100.0,), (1.0, 0.0), period=86_400.5)


# ---------------------------------------------------------------- §2 spawn


class _Counting:
    def __init__(self):
        self.calls = 0
        self.rng = np.random.default_rng(0)

    def random(self, shape):
        self.calls += 1
        return self.rng.random(shape)


def test_spawn_gives_up_after_exactly_100_restarts(monkeypatch):
    """§2: a swarm that cannot be placed is redrawn from scratch 100 times, then refused with a UserError."""
    monkeypatch.setattr(spawn, "spawn_box_side", lambda n: 0.1)  # no room for two robots 0.4 m apart
    monkeypatch.setattr(spawn, "MAX_TRIES", 2 * spawn._BLOCK)
    rng = _Counting()
    with pytest.raises(hs.UserError, match="after 100 restarts"):
        spawn.place_robots(rng, np.array([15.0, 15.0]), 2)
    assert spawn.MAX_RESTARTS == 100
    assert rng.calls == 100 * 3  # per restart: one block for robot 0, two failed blocks for robot 1


def test_spawn_centres_are_refused_only_where_floats_are_too_coarse_for_the_gap():
    """§2: at 1e14 m floats are 1/64 m apart and robots still fit 0.4 m apart; at 2e14 m (1/32 m) they are refused."""
    assert spawn.place_robots(np.random.default_rng(0), np.array([1e14, 15.0]), 3).shape == (3, 2)
    for centre in ((2e14, 15.0), (15.0, -2e14), (np.nan, 15.0), (np.inf, 0.0)):
        with pytest.raises(hs.UserError, match="too far"):
            spawn.place_robots(np.random.default_rng(0), np.array(centre), 3)


def test_the_far_from_origin_check_looks_at_the_far_edge_of_the_box():
    """§2: the box [p0 − s/2, p0 + s/2] must lie where floats are ≤ 0.025 m apart: up to its far edge."""
    edge = 2.0**47  # floats are 1/64 m apart below it, 1/32 m above
    assert spawn.place_robots(np.random.default_rng(0), np.array([edge - 2.0, 15.0]), 3).shape == (3, 2)
    with pytest.raises(hs.UserError, match="too far"):
        spawn.place_robots(np.random.default_rng(0), np.array([edge, 15.0]), 3)


def test_a_robot_gets_exactly_max_tries_draws_whatever_the_block_size(monkeypatch):
    """§2: the draw limit counts single candidates: with 20 tries and blocks of 16, the 21st candidate is not used."""
    from test_spec_rules import _script

    monkeypatch.setattr(spawn, "MAX_TRIES", 20)
    block = spawn._BLOCK
    rng = _script([[0.0, 0.0]] * 20 + [[0.9, 0.9]] * (2 * block - 20), [[0.5, 0.5]] * block + [[0.0, 0.0]])
    pos = spawn.place_robots(rng, np.array([1.5, 1.5]), 2)
    assert pos.ravel().tolist() == pytest.approx([1.5, 1.5, 0.0, 0.0])  # restarted: robot 0 from the next block


def test_a_long_bad_count_list_is_shown_shortened_to_40_characters():
    """Errors stay one short line: a bad --groups value of more than 40 characters is cut to 37 and '…'."""
    forty = "1," * 19 + "x,"  # 40 characters
    with pytest.raises(hs.UserError) as whole:
        parse_counts(forty)
    assert repr(forty) in str(whole.value)
    longer = forty + "1"
    with pytest.raises(hs.UserError) as cut:
        parse_counts(longer)
    assert repr(longer[:37] + "…") in str(cut.value) and repr(longer) not in str(cut.value)


def test_an_uneven_split_says_how_many_groups_would_be_empty():
    """§5: the refusal counts the empty groups."""
    with pytest.raises(hs.UserError, match=r"\(3 would be empty\)"):
        even_counts(2, 5)


def test_a_duration_must_be_positive_before_it_is_a_multiple():
    """§6: 0 s or less is refused as not positive; a positive one that rounds to 0 periods as not a multiple."""
    for bad in (0.0, -0.5):
        with pytest.raises(hs.UserError, match="duration must be a finite number > 0"):
            hs.Task(duration=bad)
    with pytest.raises(hs.UserError, match="not a multiple"):
        hs.Task(duration=1e-9)


def test_a_duration_within_a_millionth_of_whole_control_periods_is_taken_as_them():
    """§6: duration / 0.1 s within 10⁻⁶ (relative, at least 10⁻⁶ absolute) of a whole number is that number."""
    assert hs.Task(duration=600.0001).n_steps == 6000  # 6000.001 periods: within 6000 × 1e-6
    assert hs.Task(duration=0.1 * (1 - 0.9999999e-6)).n_steps == 1  # just within 1e-6 of one period
    for bad in (600.001, 0.1 * (1 + 1.5e-6)):
        with pytest.raises(hs.UserError, match="not a multiple"):
            hs.Task(duration=bad)
