"""The validation experiments of SPEC §8, by name, with stable ids for their episode seeds (§9)."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

from hetswarm import limits
from hetswarm.errors import UserError
from hetswarm.model.task import Task

RATIO_SHARES = (1.0, 0.75, 0.5, 0.25, 0.0)  # §8.2: group 0's share, 20:0 … 0:20
R_DISTS = (0.0, 0.25, 0.5, 0.75, 1.0, 1.25)  # §8.2
PERIODS = (1.0, 5.0, 10.0, 30.0, 60.0, 100.0)  # §8.4: period sweep, seconds
SWARM_SIZES = (10, 20, 50)  # §8.5: the paper's; `validate --sizes` picks others
ROBUSTNESS_ARENAS = ("bimodal", "linear", "banana")  # §8.6
RATIO_ROBOTS = 20  # §8.2, §8.6: N


@dataclass(frozen=True)
class Condition:
    """One configuration × controller variant: `config` keys the spawn seeds, so variants of one
    configuration (fixed vs adaptive, or the periods) share their spawns (paired, §9)."""

    experiment: str
    config: int
    arena: str
    n_robots: int
    counts: tuple[int, int]
    r_dist: float
    controller: str = "fixed"  # "fixed" or "adaptive" (§8.4)
    regulator: str = ""  # adaptive only: 'derived', a preset name or a regulator file's stem
    period: float = math.nan  # adaptive only, seconds
    engine: str = ""  # run_batch's engine ('kernel', 'mujoco'); '' the validation's own (`validate --engine`)

    @property
    def name(self) -> str:
        """Stable, unique id of the condition inside its experiment (the resume key)."""
        what = (
            f"{self.counts[0]}:{self.counts[1]}"
            if self.controller == "fixed"
            else f"adaptive[{self.regulator},{self.period:g}s]"
        )
        engine = "|mujoco" if self.engine == "mujoco" else ""  # the kinematic names are the earlier ones
        return f"{self.arena}|N={self.n_robots}|r_dist={self.r_dist:g}|{what}{engine}"

    @property
    def counts_label(self) -> str:
        return f"{self.counts[0]}:{self.counts[1]}" if self.controller == "fixed" else "adaptive"


def split(n: int, share: float) -> tuple[int, int]:
    n0 = int(round(n * share))
    return (n0, n - n0)


def _retest(t: Task, regs: dict) -> list[Condition]:
    return [Condition("retest", 0, t.arena_name, t.n_robots, t.counts, t.r_dist)]


def _ratios(t: Task, regs: dict) -> list[Condition]:
    return [
        Condition("ratios", i, t.arena_name, RATIO_ROBOTS, split(RATIO_ROBOTS, s), r)
        for i, r in enumerate(R_DISTS)
        for s in RATIO_SHARES
    ]


def _adaptive_variants(exp, config, arena, n, r, regs, period=None):
    return [
        Condition(exp, config, arena, n, split(n, 0.5), r, "adaptive", label, period or reg.period)
        for label, reg in regs.items()
    ]


def _adaptive(t: Task, regs: dict) -> list[Condition]:
    # §8.4: fixed 1:1 split vs every regulator at hand (derived, the `paper` preset, a user file)
    fixed = Condition("adaptive", 0, t.arena_name, t.n_robots, split(t.n_robots, 0.5), t.r_dist)
    return [fixed] + _adaptive_variants("adaptive", 0, t.arena_name, t.n_robots, t.r_dist, regs)


def _periods(t: Task, regs: dict) -> list[Condition]:
    label, reg = next(iter(regs.items()))  # the main regulator
    return [
        c
        for p in PERIODS
        for c in _adaptive_variants("periods", 0, t.arena_name, t.n_robots, t.r_dist, {label: reg}, p)
    ]


TRANSFER_ENGINES = ("kernel", "mujoco")  # docs/physics.md: the kinematic model of §3, then MuJoCo's rigid bodies


def _transfer(t: Task, regs: dict) -> list[Condition]:
    """docs/physics.md: the validated controller at the training configuration (its counts, and the
    fixed 1:1 split if they differ) and the adaptive controller with the main regulator, under both
    engines on the same spawns (one configuration: every variant paired)."""
    label, reg = next(iter(regs.items()))
    counts = list(dict.fromkeys([tuple(t.counts), split(t.n_robots, 0.5)]))
    out = []
    for engine in TRANSFER_ENGINES:
        out += [Condition("transfer", 0, t.arena_name, t.n_robots, c, t.r_dist, engine=engine) for c in counts]
        out.append(
            Condition(
                "transfer",
                0,
                t.arena_name,
                t.n_robots,
                split(t.n_robots, 0.5),
                t.r_dist,
                "adaptive",
                label,
                reg.period,
                engine,
            )
        )
    return out


def _fixed_vs_adaptive(exp: str, configs) -> Callable:
    """Per configuration the fixed 1:1 split and every regulator at hand, on the same spawns (§8.5, §8.6).

    `configs(task, **options)` gives (configuration index, arena, N) for each configuration."""

    def build(t: Task, regs: dict, **options) -> list[Condition]:
        out = []
        for i, arena, n in configs(t, **options):
            out.append(Condition(exp, i, arena, n, split(n, 0.5), t.r_dist))
            out += _adaptive_variants(exp, i, arena, n, t.r_dist, regs)
        return out

    return build


def size_config(n: int) -> int:
    """§9: the configuration index of swarm size N in §8.5, which keys its episode seeds: 0, 1, 2 for
    the paper's 10, 20, 50 (as before sizes could be chosen), N + 3 for any other N, so that a size's
    episodes are the same whichever other sizes run beside it."""
    return SWARM_SIZES.index(n) if n in SWARM_SIZES else n + len(SWARM_SIZES)


def _scalability_configs(t: Task, sizes: tuple[int, ...] = SWARM_SIZES) -> list[tuple[int, str, int]]:
    return [(size_config(n), t.arena_name, n) for n in sizes]


def _robustness_configs(t: Task) -> list[tuple[int, str, int]]:
    return [(i, arena, RATIO_ROBOTS) for i, arena in enumerate(ROBUSTNESS_ARENAS)]


def check_sizes(sizes) -> tuple[int, ...]:
    """The swarm sizes of §8.5 (`--sizes`), ascending: positive integers ≤ MAX_ROBOTS, each once;
    None gives the paper's SWARM_SIZES."""
    return SWARM_SIZES if sizes is None else tuple(sorted(limits.swarm_sizes("--sizes", sizes)))


def parse_sizes(text: str | None) -> tuple[int, ...]:
    """`--sizes 10,20,50` → the swarm sizes of §8.5, ascending (the paper's when None); one line if bad."""
    return SWARM_SIZES if text is None else check_sizes(limits.int_list("--sizes", text))


@dataclass(frozen=True)
class Experiment:
    """A validation experiment: its seed id (§9), the conditions it runs and what it needs first."""

    name: str
    id: int
    title: str
    section: str
    conditions: Callable[..., list[Condition]] | None = None  # (task, regulators, **options)
    needs: tuple[str, ...] = ()
    uses_regulator: bool = False
    options: tuple[str, ...] = ()  # validation settings its conditions take, as keywords (scalability: sizes)
    on_request: bool = False  # run only when `--only` names it, never by default (transfer: MuJoCo's episodes)


EXPERIMENTS: dict[str, Experiment] = {
    e.name: e
    for e in (
        Experiment("retest", 1, "Re-test of the best controller", "§8.1", _retest),
        Experiment("ratios", 2, "Ratio × distance", "§8.2", _ratios),
        Experiment("regulator", 3, "Regulator derivation", "§8.3", None, needs=("ratios",)),
        Experiment("adaptive", 4, "Adaptive controller", "§8.4", _adaptive, needs=("regulator",), uses_regulator=True),
        Experiment("periods", 5, "Regulator period sweep", "§8.4", _periods, needs=("regulator",), uses_regulator=True),
        Experiment(
            "scalability",
            6,
            "Scalability",
            "§8.5",
            _fixed_vs_adaptive("scalability", _scalability_configs),
            needs=("regulator",),
            uses_regulator=True,
            options=("sizes",),
        ),
        Experiment(
            "robustness",
            7,
            "Robustness",
            "§8.6",
            _fixed_vs_adaptive("robustness", _robustness_configs),
            needs=("regulator",),
            uses_regulator=True,
        ),
        Experiment(
            "aggregate", 8, "Aggregate of scalability and robustness", "§8.7", None, needs=("scalability", "robustness")
        ),
        # id 9 is the selection's re-test (experiments.selection); 10 the transfer to rigid bodies
        Experiment(
            "transfer",
            10,
            "Transfer to rigid-body physics",
            "docs/physics.md",
            _transfer,
            needs=("regulator",),
            uses_regulator=True,
            on_request=True,
        ),
    )
}


def parse_only(text: str | None) -> list[str]:
    """`--only a,b` → the experiment names, checked against the registry (all but the on-request ones when None)."""
    if text is None:
        return [n for n, e in EXPERIMENTS.items() if not e.on_request]
    names = [n.strip() for n in text.split(",") if n.strip()]
    bad = [n for n in names if n not in EXPERIMENTS]
    if bad or not names:
        raise UserError(
            f"unknown experiment {', '.join(map(repr, bad)) or repr(text)} in --only; valid: {', '.join(EXPERIMENTS)}"
        )
    return names


def with_needs(names: list[str], have) -> list[str]:
    """`names` plus the experiments they need whose results `have(name)` says are missing, in registry order."""
    wanted = set(names)
    stack = list(names)
    while stack:
        for need in EXPERIMENTS[stack.pop()].needs:
            if need not in wanted and not have(need):
                wanted.add(need)
                stack.append(need)
    return [n for n in EXPERIMENTS if n in wanted]
