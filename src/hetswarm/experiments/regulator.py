"""Deriving the online regulator from the ratio table, and its TOML file (SPEC §8.3, §8.4)."""

from __future__ import annotations

import math
import tomllib
from pathlib import Path

import numpy as np

from hetswarm.errors import UserError
from hetswarm.io import write_text
from hetswarm.model.arenas import SPAWN_DISTANCE, circle_light
from hetswarm.model.arenas import arena as get_arena
from hetswarm.model.regulator import PRESETS, Regulator, regulator_preset
from hetswarm.model.robot import RobotParams
from hetswarm.seeds import generator

# §8.3: band midpoints between the tested r_dist values, as fractions of the training distance
SPAWN_RADII = (0.125, 0.375, 0.625, 0.875)
# §8.3: the r_dist whose best ratio sets each band's P_green (the last band is r_dist ≥ 1.0)
BAND_R_DIST = (0.0, 0.25, 0.5, 0.75, 1.0)
TIE = 0.005  # §8.3: means within this of the best count as tied


def training_thresholds(arena_name: str = "circle") -> tuple[float, ...]:
    """Light of the training field at the spawn radii 12·{0.125, 0.375, 0.625, 0.875} m (§8.3).

    For `circle` this is the analytic field 255·(1 − r/15) (229.5, 178.5, 127.5, 76.5), not the
    grid's cell value; other fields use the mean cell light at 64 spawn centres per radius.
    """
    if arena_name == "circle":
        return tuple(circle_light(SPAWN_DISTANCE * r) for r in SPAWN_RADII)
    field = get_arena(arena_name)
    rng = generator(0, 0)
    out = []
    for r in SPAWN_RADII:
        centres = np.array([field.spawn_centre(rng, r) for _ in range(64)])
        out.append(float(field.light(centres).mean()))
    if any(a <= b for a, b in zip(out, out[1:])):
        raise UserError(
            f"the light of training arena {arena_name!r} does not fall with the spawn distance "
            f"({[round(x, 1) for x in out]}); the regulator of §8.3 needs a field like `circle`"
        )
    return tuple(out)


def best_ratio(means, counts) -> int:
    """Index of the best ratio in one r_dist row (§8.3).

    Best = highest mean; means within 0.005 of it are tied, and a tie goes to the more even split
    (smallest |n0 − n1|); among equally even splits, the higher mean, then the first listed.
    """
    means = np.asarray(means, dtype=np.float64)
    if means.size == 0 or not np.any(np.isfinite(means)):
        raise UserError("cannot pick a best ratio: no finite mean fitness in the row")
    top = np.nanmax(means)
    tied = [i for i, m in enumerate(means) if math.isfinite(m) and m >= top - TIE - 1e-12]
    return min(tied, key=lambda i: (abs(counts[i][0] - counts[i][1]), -means[i], i))


def derive_regulator(table: dict, counts, thresholds, period: float = 5.0) -> tuple[Regulator, list[int]]:
    """The regulator of §8.3 from `table` {r_dist: [mean fitness per ratio]} and the ratio `counts`.

    Returns the regulator and, per band, the index of the ratio it was taken from.
    """
    picks = []
    for r in BAND_R_DIST:
        row = table.get(r)
        if row is None:
            raise UserError(
                f"the ratio table has no row for r_dist = {r}; the regulator needs r_dist {list(BAND_R_DIST)}"
            )
        picks.append(best_ratio(row, counts))
    p_green = [counts[i][0] / (counts[i][0] + counts[i][1]) for i in picks]
    return Regulator(tuple(thresholds), tuple(p_green), period), picks


def regulator_toml(reg: Regulator, comment: str = "") -> str:
    """The regulator file: thresholds (decreasing light values), p_green (one per band), period (s)."""
    lines = [
        "# hetswarm regulator (SPEC §8.3, §8.4): band 0 is light > thresholds[0], the last band",
        "# light <= thresholds[-1]; each robot expresses group 0's network with p_green[band].",
    ]
    lines += [f"# {line}" for line in comment.splitlines() if line]
    lines += [
        f"thresholds = [{', '.join(repr(float(t)) for t in reg.thresholds)}]",
        f"p_green = [{', '.join(repr(float(p)) for p in reg.p_green)}]",
        f"period = {float(reg.period)!r}",
        "",
    ]
    return "\n".join(lines)


def save_regulator(path, reg: Regulator, comment: str = "") -> None:
    write_text(path, regulator_toml(reg, comment))


def load_regulator(path) -> Regulator:
    """A regulator from its TOML file; bad thresholds or probabilities are a UserError."""
    path = Path(path)
    if not path.is_file():
        raise UserError(f"regulator file {str(path)!r} does not exist")
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8-sig"))  # a BOM some editors write is fine
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        raise UserError(f"cannot read regulator file {str(path)!r} as TOML: {exc}") from None
    unknown = set(data) - {"thresholds", "p_green", "period"}
    missing = {"thresholds", "p_green"} - set(data)
    if missing or unknown:
        raise UserError(
            f"regulator file {str(path)!r} needs keys thresholds, p_green (and optional period); "
            f"missing {sorted(missing)}, unknown {sorted(unknown)}"
        )

    def numbers(value) -> bool:
        return isinstance(value, (int, float)) and not isinstance(value, bool)

    lists_ok = all(
        isinstance(data[k], list) and len(data[k]) <= 100 and all(numbers(v) for v in data[k])
        for k in ("thresholds", "p_green")
    )
    if not lists_ok or not numbers(data.get("period", 5.0)):
        raise UserError(
            f"regulator file {str(path)!r}: thresholds and p_green must be lists of numbers "
            "(at most 100) and period a number of seconds"
        )
    try:
        thresholds = [float(t) for t in data["thresholds"]]
        p_green = [float(p) for p in data["p_green"]]
        period = float(data.get("period", 5.0))
        reg = Regulator(tuple(thresholds), tuple(p_green), period)
        reg.period_steps(RobotParams().control_dt)  # §3: re-draws happen on control periods
        return reg
    except OverflowError:
        raise UserError(f"regulator file {str(path)!r}: a number is too large for a float") from None
    except UserError as exc:
        raise UserError(f"regulator file {str(path)!r}: {exc}") from None


def resolve_regulator(spec: str) -> tuple[str, Regulator | None]:
    """`--regulator` → (label, regulator): 'derived' (None until the ratios ran), a preset name, or a
    TOML file. A preset's name means the preset even where a file or folder of that name lies in the
    working directory (`./paper` names the file)."""
    if spec == "derived":
        return "derived", None
    if spec in PRESETS:
        return spec, regulator_preset(spec)
    if spec.endswith(".toml") or Path(spec).exists():
        return Path(spec).stem, load_regulator(spec)
    return spec, regulator_preset(spec)
