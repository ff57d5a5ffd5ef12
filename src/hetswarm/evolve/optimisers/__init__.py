"""Optimisers by name (SPEC §7, docs/optimisers.md): the registry of kinds, and the config's discriminated union.

A kind is one module of this package (see `base.py` for what it defines); `KINDS` registers it by
name, here and only here. `[optimiser] kind = "…"` in an experiment's TOML picks one; its options are
validated by that kind's `Options` alone (a pydantic discriminated union on `kind`, "cma" if absent),
so an option of another kind, or an unknown kind, is one line listing what is valid.
"""

from __future__ import annotations

from types import ModuleType
from typing import Annotated, Union

from pydantic import Discriminator, Tag

from hetswarm import limits
from hetswarm.errors import UserError
from hetswarm.evolve.optimisers import cma_es, evosax_es, map_elites
from hetswarm.evolve.optimisers.base import CommonOptions, Optimiser

__all__ = ["DEFAULT", "KINDS", "CommonOptions", "Optimiser", "OptimiserOptions", "create", "optimiser_kind"]

DEFAULT = cma_es.KIND
KINDS: dict[str, ModuleType] = {m.KIND: m for m in (cma_es, evosax_es, map_elites)}


def optimiser_kind(name) -> ModuleType:
    """The registered kind's module called `name`, or one line listing the valid names."""
    if not isinstance(name, str) or name not in KINDS:
        raise UserError(f"unknown optimiser kind {limits.shown(name)}; valid: {', '.join(KINDS)}")
    return KINDS[name]


def _kind_of(value) -> str | None:
    """The union's tag: `kind` of a table (the default kind when it has none) or of a validated section."""
    if isinstance(value, dict):
        kind = value.get("kind", DEFAULT)
        return kind if isinstance(kind, str) else repr(kind)
    return getattr(value, "kind", None)


OptimiserOptions = Annotated[
    Union[tuple(Annotated[m.Options, Tag(name)] for name, m in KINDS.items())],  # noqa: UP007 (built at runtime)
    Discriminator(_kind_of),
]


def complete(section: dict, experiment: dict) -> dict:
    """The raw [optimiser] table with its kind's defaults that depend on the rest of the experiment (a
    kind's optional `complete(section, experiment)`, e.g. map-elites' descriptors for K); else unchanged."""
    kind = section.get("kind", DEFAULT)
    fill = getattr(KINDS[kind], "complete", None) if isinstance(kind, str) and kind in KINDS else None
    return fill(dict(section), experiment) if fill is not None else section


def validate(config) -> None:
    """What a kind checks against the whole experiment (a kind's optional `validate(config)`, raising
    ValueError), when the config is loaded: map-elites' descriptors for K."""
    check_kind = getattr(optimiser_kind(config.optimiser.kind), "validate", None)
    if check_kind is not None:
        check_kind(config)


def create(config, run: int) -> Optimiser:
    """Run `run`'s optimiser at generation 0, of the config's kind."""
    return optimiser_kind(config.optimiser.kind).create(config, run)


def label(config) -> str:
    """What the log and the report call the config's optimiser, e.g. 'CMA-ES (pycma 4.5.0, σ0 1)'."""
    return optimiser_kind(config.optimiser.kind).label(config)


def measures(config) -> tuple[str, ...]:
    """The episode measures (hetswarm.evolve.measures) the config's optimiser is told beside fitness."""
    return optimiser_kind(config.optimiser.kind).measures(config)


def check(config) -> None:
    """What only the kind's library can judge (a strategy's name, its hyper-parameters), before any write."""
    optimiser_kind(config.optimiser.kind).check(config)
