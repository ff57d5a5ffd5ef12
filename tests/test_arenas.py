"""Arenas: fields, grid lookup, sources and user fields (SPEC §1, §2)."""

import numpy as np
import pytest

import hetswarm as hs
from hetswarm.model.arenas import ARENAS


@pytest.mark.parametrize("name", ARENAS)
def test_every_arena_is_750_by_750_cells_in_0_255(name):
    """§1: 0.04 m cells, 750 × 750 for L = 30; values in [0, 255]."""
    a = hs.arena(name)
    assert a.grid.shape == (750, 750)
    assert a.cell == 0.04
    assert a.grid.min() >= 0 and a.grid.max() <= 255
    assert a.light(a.source[None])[0] == a.grid.max()


def test_circle_centre_is_255_and_7_5_m_away_is_127_5():
    """§2 circle: 255·max(0, 1 − ‖p − C‖/15), within one grey level on the grid."""
    a = hs.arena("circle")
    assert a.light([[15.0, 15.0]])[0] == pytest.approx(255, abs=1)
    assert a.light([[22.5, 15.0], [15.0, 7.5]]) == pytest.approx([127.5, 127.5], abs=1)
    assert a.light([[0.5, 0.5]])[0] == 0.0  # beyond 15 m of the centre
    assert np.allclose(a.source, [15.0, 15.0], atol=0.03)


def test_linear_left_edge_is_255_and_source_on_it():
    """§2 linear: 255·(1 − x/30)."""
    a = hs.arena("linear")
    assert a.light([[0.0, 3.0]])[0] == pytest.approx(255, abs=1)
    assert a.light([[15.0, 3.0]])[0] == pytest.approx(127.5, abs=1)
    assert a.source[0] == pytest.approx(0.02)


def test_bimodal_peaks_are_255_and_midpoint_about_153_6():
    """§2 bimodal: normalised sum of two exponentials centred at (15, 7.5) and (15, 22.5)."""
    a = hs.arena("bimodal")
    assert a.light([[15.0, 7.5], [15.0, 22.5]]) == pytest.approx([255, 255], abs=1)
    assert a.light([[15.0, 15.0]])[0] == pytest.approx(153.6, abs=1)


def test_banana_maximum_at_22_5_15():
    """§2 banana: inverted log-Rosenbrock, maximum where u = v = 1, i.e. (22.5, 15)."""
    a = hs.arena("banana")
    assert np.allclose(a.source, [22.5, 15.0], atol=0.05)
    assert a.light([[22.5, 15.0]])[0] == pytest.approx(255, abs=1)


def test_light_lookup_uses_floor_of_cell_and_is_0_outside():
    """§1: c = floor(x/0.04), r = floor(y/0.04), rows are y; G = 0 outside [0, L]²."""
    grid = np.zeros((750, 750))
    grid[2, 1] = 200.0  # row 2 (y ∈ [0.08, 0.12)), column 1 (x ∈ [0.04, 0.08))
    a = hs.arena_from_array(grid, 30.0)
    assert a.light([[0.041, 0.081], [0.079, 0.119]]).tolist() == [200.0, 200.0]
    assert a.light([[0.039, 0.081], [0.041, 0.121], [0.081, 0.1]]).tolist() == [0.0, 0.0, 0.0]
    assert a.light([[-0.01, 15.0], [15.0, -1e-9], [30.0, 15.0], [15.0, 31.0]]).tolist() == [0.0] * 4


def test_unknown_arena_lists_the_valid_names():
    with pytest.raises(hs.UserError, match="circle, linear, bimodal, banana"):
        hs.arena("donut")


def test_field_from_npy_and_png(tmp_path):
    """§2: a user field from a .npy array or a greyscale PNG, with its side length."""
    from PIL import Image

    values = np.tile(np.linspace(0, 255, 60), (40, 1))  # 40 rows × 60 columns
    np.save(tmp_path / "f.npy", values)
    a = hs.arena(f"{tmp_path / 'f.npy'}:12")
    assert a.cell == pytest.approx(0.2) and a.grid.shape == (40, 60)
    assert a.light([[11.9, 1.0]])[0] == pytest.approx(255)
    img = np.zeros((50, 50), dtype=np.uint8)
    img[0, :] = 255  # the top row of the image is the largest y
    Image.fromarray(img).save(tmp_path / "f.png")
    b = hs.arena_from_file(tmp_path / "f.png", 5.0)
    assert b.light([[2.5, 4.95]])[0] == 255 and b.light([[2.5, 0.05]])[0] == 0


@pytest.mark.parametrize(
    "values, message",
    [
        (np.zeros(5), "2-D"),
        (np.array([[1.0, np.nan]]), "NaN"),
        (np.array([[0.0, 300.0]]), r"\[0, 255\]"),
        (np.array([[-1.0, 3.0]]), r"\[0, 255\]"),
    ],
)
def test_bad_field_arrays_are_user_errors(tmp_path, values, message):
    np.save(tmp_path / "bad.npy", values)
    with pytest.raises(hs.UserError, match=message):
        hs.arena_from_file(tmp_path / "bad.npy", 30.0)


def test_unreadable_or_missing_field_file(tmp_path):
    (tmp_path / "junk.npy").write_bytes(b"not numpy")
    with pytest.raises(hs.UserError, match="cannot read"):
        hs.arena_from_file(tmp_path / "junk.npy", 30.0)
    with pytest.raises(hs.UserError, match="does not exist"):
        hs.arena_from_file(tmp_path / "none.npy", 30.0)
