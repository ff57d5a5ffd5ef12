"""What a controller kind is: the interface every module in `hetswarm.model.controllers` fills (SPEC §5).

A kind says how long a group's genome is, which arrays it draws once per run and keeps fixed
(the reservoirs of the paper's networks), how a robot's network turns its 9 inputs (§4) into the
outputs (v, w) ∈ [−1, 1]² of §3, once as readable NumPy for the reference and once as the
kernel's numba step. The wheel mapping of §3 is the simulator's, not the controller's.
"""

from __future__ import annotations

import types
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from hetswarm.model.sensors import N_INPUTS

N_OUTPUTS = 2  # (v, w), §3
HIDDEN = 9  # §5: both hidden layers have the input's size
__all__ = ["HIDDEN", "N_INPUTS", "N_OUTPUTS", "ControllerKind", "specialise"]


def specialise(function, name: str, **constants):
    """A copy of `function` named `name` that reads `constants` as globals: numba compiles them
    in as constants, so one source gives, say, a loop of fixed length the compiler unrolls and a
    general one (give each copy its own `name`: numba's cache files are named after it)."""
    copy = types.FunctionType(function.__code__, {**function.__globals__, **constants}, name)
    copy.__qualname__, copy.__doc__ = name, function.__doc__
    return copy


@dataclass(frozen=True)
class ControllerKind:
    """One controller kind, registered by `name` in `hetswarm.model.controllers.KINDS`.

    - `genes(hidden)`: genome length of one group; a genome holds K such blocks, group 0 first.
    - `fixed(k, hidden)`: {name: shape} of the arrays drawn once per run and never evolved.
    - `draw(rng, k, hidden)`: those arrays, from the run's own generator (§9).
    - `forward(fixed, weights, hidden, inputs, network)`: the NumPy reference: weights (K, genes),
      inputs (N, 9), network (N,) the network each robot expresses → outputs (N, 2) in [−1, 1].
    - `kernel_arrays(fixed, weights, hidden)`: weights (E, K, genes) → the tuple of arrays `act` reads.
    - `act(arrays, e, inputs, network, out, work)`: numba step of episode e, writing out (N, 2).
    - `work(hidden)`: a numba function giving `act`'s scratch (e.g. a tuple of arrays); the kernel
      calls it once per episode, so `act` allocates nothing per control period.
    - `act_lanes` (optional): the same step for a block of episodes side by side in SIMD lanes,
      `act_lanes(arrays, eps, active, inputs, network, out, scratch)` with eps, active (LANES,) the
      block's episodes and which are real, inputs (LANES, N, 9), network (LANES, N), out
      (LANES, N, 2), scratch a float64 (4 + 2·H, LANES) array: it must give every lane `act`'s
      bits (docs/performance.md, "Lanes"). Without it the laned kernel calls `act` per lane.
    """

    name: str
    summary: str
    genes: Callable[[int], int]
    fixed: Callable[[int, int], dict[str, tuple[int, ...]]]
    draw: Callable[[np.random.Generator, int, int], dict[str, np.ndarray]]
    forward: Callable[[dict, np.ndarray, int, np.ndarray, np.ndarray], np.ndarray]
    kernel_arrays: Callable[[dict, np.ndarray, int], tuple]
    act: Any  # a numba dispatcher
    work: Any  # a numba dispatcher
    act_lanes: Any = None  # a numba dispatcher, or None: `act` once per lane
