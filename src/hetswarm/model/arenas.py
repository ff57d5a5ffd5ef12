"""Light fields, sources and spawn rules of the arenas (SPEC §1, §2)."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from hetswarm import fmath, limits
from hetswarm.errors import UserError

CELL = 0.04  # §1: side of a grid cell, metres
SIDE = 30.0  # §1: L, the built-in arenas' side, metres
CENTRE = (15.0, 15.0)  # §2: C
SPAWN_DISTANCE = 12.0  # §2: metres from C to the spawn centre of `circle` at r_dist = 1


def _distance(dx, dy):
    """√(dx² + dy²), correctly rounded from the rounded sum: the same bits everywhere (np.hypot is the C library's)."""
    return np.sqrt(dx * dx + dy * dy)


def wrap(angle):
    """Wrap angles (scalar or array) to [-π, π) (SPEC: units)."""
    return angle - 2.0 * math.pi * np.floor((angle + math.pi) / (2.0 * math.pi))


@dataclass(frozen=True, eq=False)
class Arena:
    """A light field on a grid of `cell`-sized squares, its source and its spawn rule.

    `grid` has shape (rows, cols) = (y, x); cell (r, c) holds G at its centre (§1).
    """

    name: str
    grid: np.ndarray = field(repr=False)
    cell: float
    spawn_centre: Callable[[np.random.Generator, float], np.ndarray] = field(repr=False)

    @property
    def side(self) -> float:
        """Width of the arena along x, metres."""
        return self.grid.shape[1] * self.cell

    @property
    def source(self) -> np.ndarray:
        """(x, y) of the brightest cell's centre; ties go to the cell nearest the arena centre."""
        rows, cols = np.nonzero(self.grid == self.grid.max())
        xs, ys = (cols + 0.5) * self.cell, (rows + 0.5) * self.cell
        mid = np.array(self.grid.shape[::-1]) * self.cell / 2.0
        k = np.argmin(_distance(xs - mid[0], ys - mid[1]))  # argmin: first (row-major) on ties
        return np.array([xs[k], ys[k]])

    def light(self, points, ceil: bool = False) -> np.ndarray:
        """G at each point of an (M, 2) array of positions; 0 outside the arena (§1).

        `ceil`: the released code's lookup (`light_cell`, utils/Sensors.py grad_sensor): cell index
        ceil(x / cell) per axis, and an index outside the grid replaced by 0, so that a point
        outside reads the grid's first row or column, not 0.
        """
        p = np.asarray(points, dtype=np.float64).reshape(-1, 2)
        rows, cols = self.grid.shape
        if ceil:
            c = np.ceil(p[:, 0] / self.cell)
            r = np.ceil(p[:, 1] / self.cell)
            c = np.where((c >= 0) & (c < cols), c, 0).astype(np.int64)
            r = np.where((r >= 0) & (r < rows), r, 0).astype(np.int64)
            return self.grid[r, c].astype(np.float64)
        c = np.floor(p[:, 0] / self.cell)  # §1: floor, not ceil (§11)
        r = np.floor(p[:, 1] / self.cell)
        inside = (c >= 0) & (c < cols) & (r >= 0) & (r < rows)
        out = np.zeros(len(p))
        out[inside] = self.grid[r[inside].astype(np.int64), c[inside].astype(np.int64)]
        return out


def cell_centres(side: float = SIDE, cell: float = CELL) -> tuple[np.ndarray, np.ndarray]:
    """x and y of every cell centre as (rows, cols) arrays."""
    n = int(round(side / cell))
    centres = (np.arange(n) + 0.5) * cell
    return np.meshgrid(centres, centres)  # x varies along columns, y along rows


def _circle_field(x, y):
    return 255.0 * np.maximum(0.0, 1.0 - _distance(x - 15.0, y - 15.0) / 15.0)


def circle_light(distance: float) -> float:
    """G of the `circle` field at `distance` metres from C, from the formula rather than the grid (§1).

    Written 255·(15 − d)/15, so that §8.3's thresholds are exact (229.5, ..., 76.5); the grid's
    255·(1 − d/15) can differ from it in the last bit.
    """
    return 255.0 * max(0.0, 15.0 - distance) / 15.0


def _linear_field(x, y):
    return 255.0 * (1.0 - x / 30.0)


def _bimodal_field(x, y):
    g = fmath.exp(-_distance(x - 15.0, y - 7.5) / 7.5) + fmath.exp(-_distance(x - 15.0, y - 22.5) / 7.5)
    return 255.0 * (g - g.min()) / (g.max() - g.min())


def _banana_field(x, y):
    u = -2.0 + 4.0 * x / 30.0
    v = -1.0 + 4.0 * y / 30.0
    f = (1.0 - u) ** 2 + 100.0 * (v - u**2) ** 2
    return 255.0 * (1.0 - fmath.log1p(f) / fmath.log1p(f.max()))


def _spawn_circle(rng: np.random.Generator, r_dist: float) -> np.ndarray:
    alpha = rng.uniform(0.0, 2.0 * math.pi)  # §2: p0 = C + 12·r_dist·(cos α, sin α)
    return np.array(CENTRE) + SPAWN_DISTANCE * r_dist * np.array([fmath.cos(alpha), fmath.sin(alpha)])


def _spawn_top_edge(rng: np.random.Generator, r_dist: float) -> np.ndarray:
    return np.array([15.0 + 24.0 * r_dist * (rng.random() - 0.5), 27.0])  # §2 linear, bimodal


def _spawn_banana(rng: np.random.Generator, r_dist: float) -> np.ndarray:
    return rng.uniform(15.0, 27.0, size=2)  # §2: p0 ~ U([15, 27]²), r_dist unused


_BUILTIN = {
    "circle": (_circle_field, _spawn_circle),
    "linear": (_linear_field, _spawn_top_edge),
    "bimodal": (_bimodal_field, _spawn_top_edge),
    "banana": (_banana_field, _spawn_banana),
}
ARENAS = tuple(_BUILTIN)
_cache: dict[str, Arena] = {}


def arena(name: str | Arena) -> Arena:
    """The built-in arena called `name` (see ARENAS), or a field file given as 'PATH:SIDE'."""
    if isinstance(name, Arena):
        return name
    if name in _cache:
        return _cache[name]
    if name in _BUILTIN:
        field_fn, spawn = _BUILTIN[name]
        x, y = cell_centres()
        grid = field_fn(x, y)
        grid.setflags(write=False)
        _cache[name] = Arena(name, grid, CELL, spawn)
        return _cache[name]
    if ":" in name and not name.startswith(":"):
        path, _, side = name.rpartition(":")
        try:
            side_m = float(side)
        except ValueError:
            side_m = None
        if side_m is not None:
            return arena_from_file(path, side_m)
    raise UserError(
        f"unknown arena {name!r}; valid: {', '.join(ARENAS)}, or a field file as PATH.npy:SIDE / PATH.png:SIDE"
    )


def arena_from_array(values, side: float, name: str = "custom") -> Arena:
    """An arena from a 2-D array of light values (rows = y) covering `side` metres along x."""
    dtype = getattr(values, "dtype", None)
    if dtype is not None and dtype.kind not in "biuf":  # strings, complex, records, datetimes
        raise UserError(f"field {name!r} must hold light values (numbers), got dtype {dtype}")
    shape = np.shape(values) if dtype is not None else None
    if shape is not None and len(shape) == 2:
        limits.check_memory(f"field {name!r} of {shape[0]:,} × {shape[1]:,} cells", 8.0 * shape[0] * shape[1])
    try:
        grid = np.array(values, dtype=np.float64)
    except (TypeError, ValueError, OverflowError):
        raise UserError(f"field {name!r} must be a 2-D array of numbers") from None
    if grid.ndim != 2 or min(grid.shape) < 1:
        raise UserError(f"field {name!r} must be a 2-D array, got shape {grid.shape}")
    if not np.all(np.isfinite(grid)):
        raise UserError(f"field {name!r} contains NaN or infinite values")
    if grid.min() < 0 or grid.max() > 255:
        raise UserError(f"field {name!r} has values in [{grid.min():g}, {grid.max():g}]; they must lie in [0, 255]")
    limits.check_number("field side", side, 0.0, limits.MAX_FIELD_SIDE, low_open=True, why="metres along x")
    grid.setflags(write=False)
    cell = side / grid.shape[1]
    made = Arena(name, grid, cell, lambda rng, r: None)
    source = made.source
    radius = 0.4 * side  # like `circle`: 12 m of a 30 m arena, around the field's source

    def spawn(rng: np.random.Generator, r_dist: float) -> np.ndarray:
        alpha = rng.uniform(0.0, 2.0 * math.pi)
        return source + radius * r_dist * np.array([fmath.cos(alpha), fmath.sin(alpha)])

    return Arena(name, grid, cell, spawn)


def arena_from_file(path: str | Path, side: float) -> Arena:
    """An arena from a `.npy` array or a greyscale PNG whose width spans `side` metres (§2)."""
    path = Path(path)
    if not path.is_file():
        raise UserError(f"field file {str(path)!r} does not exist")
    try:
        if path.suffix.lower() == ".npy":
            values = np.load(path, mmap_mode="r", allow_pickle=False)  # shape and dtype checked before reading
            if not isinstance(values, np.ndarray):
                raise UserError(f"field file {str(path)!r} is not a .npy array")
        elif path.suffix.lower() == ".png":
            from PIL import Image

            with Image.open(path) as img:
                cols, rows = img.size
                limits.check_memory(f"field image {str(path)!r} of {rows:,} × {cols:,} pixels", 8.0 * rows * cols)
                if img.mode not in ("L", "I", "I;16", "F"):
                    raise UserError(f"field image {str(path)!r} is not greyscale (mode {img.mode})")
                # image row 0 is the top; our row 0 is y = 0 (bottom)
                values = np.asarray(img, dtype=np.float64)[::-1]
        else:
            raise UserError(f"field file {str(path)!r} must be .npy or .png")
    except UserError:
        raise
    except Exception as exc:  # unreadable or corrupt file
        raise UserError(f"cannot read field file {str(path)!r}: {exc}") from None
    try:
        return arena_from_array(values, side, name=path.stem)
    except UserError:
        raise
    except Exception as exc:  # a truncated memory-mapped file fails when read
        raise UserError(f"cannot read field file {str(path)!r}: {exc}") from None
