"""Per-episode metrics by name (§6), for what an optimiser needs beside fitness: behaviour descriptors.

`fitness`, `order` (mean Φ), `light` (mean light / 255) of the whole swarm, and `fitness_gK`,
`order_gK`, `light_gK` of sub-group K; every one lies in [0, 1] for the built-in fitness functions.
"""

from __future__ import annotations

import re

import numpy as np

from hetswarm.errors import UserError
from hetswarm.sim.batch import BatchResult

SWARM = ("fitness", "order", "light")
_GROUP = re.compile(r"^(fitness|order|light)_g(\d{1,3})$")


def valid_names(n_groups: int) -> list[str]:
    return list(SWARM) + [f"{m}_g{k}" for k in range(n_groups) for m in SWARM]


def check(names, n_groups: int) -> tuple[str, ...]:
    """`names` as a tuple, or one line naming the first unknown one and listing the valid ones."""
    valid = valid_names(n_groups)
    for name in names:
        if name not in valid:
            shown = ", ".join(valid[: 3 + 3 * min(n_groups, 3)]) + (", …" if n_groups > 3 else "")
            raise UserError(f"unknown episode measure {name!r} for {n_groups} group(s); valid: {shown}")
    return tuple(names)


def group_of(name: str) -> int | None:
    """The sub-group a measure's name refers to (`light_g1` → 1), None for a measure of the whole swarm."""
    group = _GROUP.match(name)
    return int(group[2]) if group else None


def of(result: BatchResult, names) -> np.ndarray:
    """(E, M) values of the named measures for each episode of `result`."""
    columns = []
    for name in names:
        group = _GROUP.match(name)
        if group:
            columns.append(getattr(result, f"group_{group[1]}")[:, int(group[2])])
        else:
            columns.append(getattr(result, name))
    return np.column_stack(columns) if columns else np.empty((len(result.fitness), 0))
