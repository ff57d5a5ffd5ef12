"""The paper's model or the authors' released code, aspect by aspect (SPEC §11, docs/fidelity.md).

hetswarm follows the paper's text. The paper's numbers came from the authors' released code
(fudavd/EC_swarm, branch GECCO_2024), which differs from the text in six named ways; each is an
aspect that a `Model` switches from "paper" (today's behaviour) to "released":

- `network`: the released network (controller kind `released`): h = softplus(W_h · s), o = logistic(W_out · h);
- `wheels`: wheel speed limit ±0.147 m/s instead of ±0.14;
- `empty_quadrant`: an empty quadrant reads 2.0 m instead of 2.01;
- `light_cell`: cell index ceil(x / cell) per axis, an index outside the grid replaced by 0;
- `regulator`: the adaptive controller re-draws at every control period, with the released thresholds;
- `spawn`: all N positions drawn at once, the whole set redrawn while any pair is too close.

A model is named `paper`, `released`, `paper+network+spawn` (the paper with the named aspects
switched) or `released-network` (the released code with the named aspects back to the paper's).
"""

from __future__ import annotations

from dataclasses import dataclass

from hetswarm import limits
from hetswarm.errors import UserError

ASPECTS = ("network", "wheels", "empty_quadrant", "light_cell", "regulator", "spawn")
PAPER, RELEASED = "paper", "released"

# the settings an aspect decides: aspect → (setting, paper value, released value); "controller" is the
# task's controller kind, the others are RobotParams fields
DECIDES = {
    "network": ("controller", "reservoir", "released"),
    "wheels": ("wheel_max", 0.14, 0.147),  # 7 rad/s joint limit × 0.021 m wheel radius (models/thymio/model.urdf)
    "empty_quadrant": ("empty_distance", 2.01, 2.0),  # Sensors.distance_sensor_4dir: output[output == 0] = 2.0
}

# the released adaptive controller (utils/Controllers.py, adaptiveNNController): five bands
RELEASED_THRESHOLDS = (229.14699, 178.0845, 127.02098, 75.957306)
RELEASED_P_GREEN = (1.0, 0.75, 0.75, 0.5, 0.5)
RELEASED_HEADING_SPAN = 6.28  # released spawn headings: 6.28 · U[0, 1), not 2π


@dataclass(frozen=True)
class Model:
    """Which aspects follow the released code; the others follow the paper (the default: none)."""

    released: frozenset[str] = frozenset()

    def __post_init__(self):
        object.__setattr__(self, "released", frozenset(self.released))
        unknown = sorted(self.released - set(ASPECTS))
        if unknown:
            raise UserError(f"unknown model aspect {unknown[0]!r}; valid: {', '.join(ASPECTS)}")

    @classmethod
    def parse(cls, text) -> Model:
        """'paper', 'released', 'paper+network+spawn' or 'released-network' → a Model (one line if not)."""
        if isinstance(text, Model):
            return text
        if not isinstance(text, str) or len(text) > 200:
            raise UserError(
                f"a model must be a name like paper, released or paper+network+spawn, got {limits.shown(text)}"
            )
        name = text.strip()
        for base, sign in ((PAPER, "+"), (RELEASED, "-")):
            if name == base or name.startswith(base + sign):
                named = [a.strip() for a in name[len(base) :].split(sign)[1:]]
                bad = [a for a in named if a not in ASPECTS]
                if bad or len(set(named)) != len(named):
                    what = f"unknown aspect {bad[0]!r}" if bad else "an aspect named twice"
                    raise UserError(f"model {text!r} has {what}; aspects: {', '.join(ASPECTS)}")
                return cls(frozenset(named) if base == PAPER else frozenset(ASPECTS) - set(named))
        raise UserError(
            f"unknown model {text!r}; valid: paper, released, paper+ASPECT+… or released-ASPECT-… "
            f"with aspects {', '.join(ASPECTS)}"
        )

    @property
    def name(self) -> str:
        """The canonical name: 'paper', 'released', 'paper+…' (the aspects switched, in ASPECTS order)
        or, when fewer aspects follow the paper than the released code, 'released-…' (those)."""
        if not self.released:
            return PAPER
        kept = [a for a in ASPECTS if a not in self.released]
        if len(kept) < len(self.released):
            return "-".join([RELEASED, *kept])
        return "+".join([PAPER, *(a for a in ASPECTS if a in self.released)])

    def __str__(self) -> str:
        return self.name

    def follows(self, aspect: str) -> str:
        """'released' or 'paper' for one aspect."""
        if aspect not in ASPECTS:
            raise UserError(f"unknown model aspect {aspect!r}; valid: {', '.join(ASPECTS)}")
        return RELEASED if aspect in self.released else PAPER

    def __contains__(self, aspect: str) -> bool:
        return aspect in self.released

    def switched(self, *aspects: str, to: str = RELEASED) -> Model:
        """This model with `aspects` set to `to` ('released' or 'paper')."""
        bad = [a for a in aspects if a not in ASPECTS]
        if bad:
            raise UserError(f"unknown model aspect {bad[0]!r}; valid: {', '.join(ASPECTS)}")
        return Model(self.released | set(aspects) if to == RELEASED else self.released - set(aspects))

    @property
    def light_ceil(self) -> bool:
        return "light_cell" in self.released

    @property
    def whole_set_spawn(self) -> bool:
        return "spawn" in self.released

    def settings(self, since: Model | None = None) -> dict:
        """{setting: value} this model decides: the released value of each aspect it switches, and,
        coming from model `since`, the paper's value of each aspect `since` switched and it does not."""
        out = {}
        for aspect, (name, paper_value, released_value) in DECIDES.items():
            if aspect in self.released:
                out[name] = released_value
            elif since is not None and aspect in since.released:
                out[name] = paper_value
        return out

    def conflicts(self, given: dict) -> list[str]:
        """One sentence per setting in `given` {setting: value} that this model decides otherwise."""
        out = []
        for aspect, (name, _, value) in DECIDES.items():
            if aspect not in self.released or name not in given or given[name] == value:
                continue
            if name == "controller":
                out.append(
                    f"model {self.name} uses the released network (controller kind 'released'), "
                    f"but the controller is {given[name]!r}"
                )
            else:
                out.append(
                    f"model {self.name} sets robot {name} = {value:g} ({aspect}); it is given as {given[name]!r}"
                )
        return out
