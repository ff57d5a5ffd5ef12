"""Seeds keyed by what an episode is, never by when or where it runs (SPEC §9)."""

from __future__ import annotations

import numpy as np

from hetswarm import fmath
from hetswarm.errors import UserError

# second-level keys under an episode's own seed
SPAWN, REGULATOR = 0, 1


def seed_sequence(seed, *key: int) -> np.random.SeedSequence:
    """The SeedSequence of `seed` (an int or a SeedSequence) extended by `key`.

    `seed_sequence(s, a, b)` is the child that `SeedSequence(s).spawn` would give at path a → b,
    built without mutating anything, so it is the same whoever asks for it and in what order.
    """
    if isinstance(seed, np.random.SeedSequence):
        return np.random.SeedSequence(seed.entropy, spawn_key=tuple(seed.spawn_key) + tuple(int(k) for k in key))
    if isinstance(seed, (bool, np.bool_)) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise UserError(f"seed must be a non-negative integer, got {seed!r}")
    return np.random.SeedSequence(int(seed), spawn_key=tuple(int(k) for k in key))


def generator(seed, *key: int) -> np.random.Generator:
    """A private PCG64 Generator for `seed` extended by `key`."""
    return np.random.Generator(np.random.PCG64(seed_sequence(seed, *key)))


def seed_label(seed: np.random.SeedSequence) -> str:
    """A printable name of an episode seed: 'entropy/k1/k2/…'."""
    return "/".join(str(x) for x in (seed.entropy, *seed.spawn_key))


def standard_normal(rng: np.random.Generator, shape) -> np.ndarray:
    """N(0, 1) draws of `shape` from rng's uniforms by Box and Muller's transform, in `hetswarm.fmath`.

    numpy's own `standard_normal` takes the tails of its ziggurat through the C library's log1p,
    whose last bit differs between libraries (glibc, macOS, Windows): these are the same on every
    machine (SPEC §9). Pairs (u₁, u₂) of rng.random(): r = √(−2 log(1 − u₁)), z = r cos 2πu₂ and
    r sin 2πu₂, the cosines first; ⌈n / 2⌉ pairs for n draws.
    """
    shape = tuple(int(k) for k in np.atleast_1d(shape))
    n = int(np.prod(shape, dtype=np.int64))
    pairs = (n + 1) // 2
    u = rng.random((2, pairs))
    r = np.sqrt(-2.0 * fmath.log(1.0 - u[0]))  # 1 − u₁ in (0, 1]: log finite
    sin, cos = fmath.sincos(2.0 * np.pi * u[1])
    return np.concatenate([r * cos, r * sin])[:n].reshape(shape)
