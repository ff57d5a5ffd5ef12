"""The replication's forest plot (docs/replication.md): per main effect, one row per seed and the pooled row."""

from __future__ import annotations

import math
from pathlib import Path

from hetswarm.experiments.replication import EFFECTS, FOREST
from hetswarm.report import style


def forest_figure(records: list[dict], pooled: dict, stem) -> list[Path]:
    """One panel per effect of FOREST that the seeds have: each seed's estimate and 95 % interval, the
    random-effects mean (diamond) and its interval, zero, and the paper's value (SPEC §10) where it has one.
    Writes STEM.png and STEM.pdf; returns them."""
    style.apply()
    import matplotlib.pyplot as plt

    keys = [k for k in FOREST if k in pooled]
    cols = min(5, max(1, len(keys)))
    rows = max(1, math.ceil(len(keys) / cols))
    n = len(records)
    fig, axes = plt.subplots(
        rows, cols, figsize=(2.6 * cols, 0.9 + (0.28 * (n + 2) + 0.8) * rows), sharey=True, squeeze=False
    )
    labels = [f"seed {r['seed']}" for r in records] + ["pooled (RE)"]
    ys = list(range(n + 1))[::-1]  # the first seed on top, the pooled row last
    for ax, key in zip(axes.flat, keys):
        for y, rec in zip(ys, records):
            e = rec["effects"].get(key)
            if e and math.isfinite(e["estimate"]):
                ax.errorbar(
                    e["estimate"],
                    y,
                    xerr=[[e["estimate"] - e["low"]], [e["high"] - e["estimate"]]],
                    fmt="s",
                    ms=4,
                    color=style.SWARM_COLOUR,
                    ecolor="0.35",
                    capsize=2,
                    lw=1,
                )
        p = pooled[key]
        if math.isfinite(p["mean"]):
            lo, hi = (p["low"], p["high"]) if math.isfinite(p["low"]) else (p["mean"], p["mean"])
            ax.fill([lo, p["mean"], hi, p["mean"]], [0, 0.25, 0, -0.25], color=style.group_colour(2), zorder=3)
        ax.axvline(0.0, color="0.5", lw=0.8, ls="-")
        if EFFECTS[key][1] is not None:
            ax.axvline(EFFECTS[key][1], color=style.group_colour(1), lw=1.2, ls="--", label="paper (SPEC §10)")
        ax.set_title(EFFECTS[key][0], fontsize=8)
        ax.set_yticks(ys, labels)
        ax.set_ylim(-0.8, n + 0.6)
    for ax in list(axes.flat)[len(keys) :]:
        ax.set_visible(False)
    handles, names = [], []
    for ax in axes.flat:
        for h, lab in zip(*ax.get_legend_handles_labels()):
            if lab not in names:
                handles.append(h)
                names.append(lab)
    if handles:
        fig.legend(handles, names, loc="upper right", fontsize=8)
    fig.suptitle("Effects across evolution seeds: estimate and 95 % interval (pooled: DerSimonian–Laird, HK)")
    fig.tight_layout(rect=(0, 0, 1, 0.97))
    paths = style.save(fig, stem)
    plt.close(fig)
    return paths
