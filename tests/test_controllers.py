"""Reservoir networks, sub-groups and the genome layout (SPEC §5)."""

import numpy as np
import pytest

import hetswarm as hs
from hetswarm.controller import load_networks, save_networks
from hetswarm.model.controllers import reservoir
from hetswarm.seeds import generator


def test_reservoir_forward_matches_the_formula_by_hand():
    """§5: y = tanh(W_out · ReLU(W_2 · ReLU(W_1 · s))), no biases."""
    res = hs.draw_reservoirs(generator(3), 1)
    w_out = generator(4).uniform(-1, 1, (1, 2, 9))
    s = generator(5).uniform(-1, 1, 9)
    w1, w2 = res.fixed["w1"], res.fixed["w2"]
    h1 = [max(0.0, sum(w1[0, a, b] * s[b] for b in range(9))) for a in range(9)]
    h2 = [max(0.0, sum(w2[0, a, b] * h1[b] for b in range(9))) for a in range(9)]
    y = [np.tanh(sum(w_out[0, o, a] * h2[a] for a in range(9))) for o in range(2)]
    assert res.forward(w_out.reshape(1, 18), s[None], np.array([0]))[0] == pytest.approx(y, abs=1e-14)
    assert reservoir.two_layers(w1, w2, w_out, s[None], np.array([0]))[0] == pytest.approx(y, abs=1e-14)


def test_reservoir_weights_are_uniform_minus_1_1_and_seeded():
    """§5: W_1, W_2 ∈ ℝ^{9×9} from U[−1, 1], drawn from the run's seed."""
    a, b = hs.draw_reservoirs(generator(9), 2), hs.draw_reservoirs(generator(9), 2)
    assert a.fixed["w1"].shape == (2, 9, 9) and a.fixed["w2"].shape == (2, 9, 9)
    assert np.array_equal(a.fixed["w1"], b.fixed["w1"]) and np.array_equal(a.fixed["w2"], b.fixed["w2"])
    assert -1 <= a.fixed["w1"].min() < -0.8 and 0.8 < a.fixed["w1"].max() <= 1


def test_genome_slices_per_group_row_major():
    """§5: x[18k : 18k+18] is W_out^k row-major; first 9 → v, next 9 → w."""
    res = hs.draw_reservoirs(generator(1), 3)
    genome = np.arange(54.0)
    weights = res.weights(genome)
    assert weights.shape == (3, 18) and res.genes_per_group == 18 and res.genome_length == 54
    w_out = weights.reshape(3, 2, 9)
    assert w_out[1, 0].tolist() == list(range(18, 27))
    assert w_out[2, 1].tolist() == list(range(45, 54))


def test_each_group_drives_its_robots_with_its_own_network():
    """§5: robots 0 … n_1−1 are group 0, the next n_2 group 1, each with its reservoir and W_out."""
    assert hs.Task(n_robots=5, counts=(2, 0, 3)).groups.tolist() == [0, 0, 2, 2, 2]
    res = hs.draw_reservoirs(generator(2), 2)
    w_out = generator(3).uniform(-1, 1, (2, 2, 9))
    s = np.tile(generator(4).uniform(-1, 1, 9), (2, 1))
    y = res.forward(w_out.reshape(2, 18), s, np.array([0, 1]))
    single = hs.Reservoirs(res.fixed["w1"][1:], res.fixed["w2"][1:])
    assert y[1] == pytest.approx(single.forward(w_out[1:].reshape(1, 18), s[:1], np.array([0]))[0])
    assert not np.allclose(y[0], y[1])


@pytest.mark.parametrize(
    "bad, message", [(np.zeros(35), "36"), (np.full(36, np.nan), "NaN"), (np.full(36, np.inf), "infinite")]
)
def test_bad_genomes_are_user_errors(bad, message):
    with pytest.raises(hs.UserError, match=message):
        hs.draw_reservoirs(generator(1), 2).weights(bad)


def test_reservoirs_round_trip_through_npz(tmp_path):
    """§5: the reservoirs are saved with the run."""
    res = hs.draw_reservoirs(generator(1), 2)
    save_networks(tmp_path / "r.npz", res)
    back = load_networks(tmp_path / "r.npz")
    assert back.kind == "reservoir" and (back.n_groups, back.hidden) == (2, 9)
    assert np.array_equal(back.fixed["w1"], res.fixed["w1"]) and np.array_equal(back.fixed["w2"], res.fixed["w2"])


def test_atomic_writes_leave_no_temp_file_and_normal_permissions(tmp_path):
    """Writes are atomic (temp file + os.replace) and readable like any other file."""
    import os
    import stat

    from hetswarm.io import write_text

    write_text(tmp_path / "a.txt", "one")
    write_text(tmp_path / "a.txt", "two")
    assert (tmp_path / "a.txt").read_text() == "two"
    assert [p.name for p in tmp_path.iterdir()] == ["a.txt"]
    umask = os.umask(0)
    os.umask(umask)
    assert stat.S_IMODE((tmp_path / "a.txt").stat().st_mode) == 0o666 & ~umask
