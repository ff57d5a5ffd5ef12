"""Figures of the validation experiments (SPEC §8): Table 3 heat-map, Figure 7, fixed vs adaptive, periods."""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from hetswarm.report import style

if TYPE_CHECKING:
    from hetswarm.experiments.validation_dir import ValidationDirectory

N_SNAPSHOTS = 6  # Figure 6 of the paper


def snapshot_times(duration: float, n: int = N_SNAPSHOTS) -> list[float]:
    """Evenly spaced snapshot times over the episode, on the 0.1 s control grid (§8.1)."""
    return [round(t, 1) for t in np.linspace(0.0, duration, n)]


def ratio_heatmap(summary, stem) -> list[Path]:
    """Table 3: mean fitness per r_dist × ratio, best per row boxed solid, not significantly different dashed."""
    import matplotlib.pyplot as plt
    from matplotlib.patches import Rectangle

    style.apply()
    f = summary.facts
    labels, r_dists = f["labels"], f["r_dists"]
    grid = np.array([f["means"][r] for r in r_dists])
    fig, ax = plt.subplots(figsize=(1.1 * len(labels) + 1.6, 0.5 * len(r_dists) + 1.2))
    im = ax.imshow(grid, cmap=style.FIELD_CMAP, vmin=0.0, vmax=max(1e-9, np.nanmax(grid)), aspect="auto")
    ax.grid(False)
    for i, r in enumerate(r_dists):
        for j in range(len(labels)):
            value = grid[i, j]
            dark = value < 0.6 * np.nanmax(grid)
            ax.text(
                j,
                i,
                f"{value:.3f}",
                ha="center",
                va="center",
                color="white" if dark else "black",
                fontsize=8,
                fontweight="bold" if f["flags"][r][j] == "best" else "normal",
            )
            flag = f["flags"][r][j]
            if flag:
                ax.add_patch(
                    Rectangle(
                        (j - 0.46, i - 0.42),
                        0.92,
                        0.84,
                        fill=False,
                        lw=1.6 if flag == "best" else 1.1,
                        ls="-" if flag == "best" else "--",
                        ec="#E69F00" if flag == "best" else "#56B4E9",
                    )
                )
    ax.set_xticks(range(len(labels)), [f"{c}" for c in labels])
    ax.set_yticks(range(len(r_dists)), [f"{r:g}" for r in r_dists])
    ax.set_xlabel("ratio group 0 (green) : group 1 (red)")
    ax.set_ylabel("spawn distance ratio r_dist")
    ax.set_title("Mean fitness (solid box: best of row; dashed: not significantly different)", fontsize=8)
    fig.colorbar(im, ax=ax, label="mean fitness", shrink=0.85)
    paths = style.save(fig, stem)
    plt.close(fig)
    return paths


def retest_figure(trace: dict, stem, times: list[float] | None = None) -> list[Path]:
    """Figure 7: l_t (swarm and per group) on top, Φ_t below, vertical lines at the snapshot times."""
    import matplotlib.pyplot as plt

    style.apply()
    t = np.asarray(trace["metric_time"])
    times = snapshot_times(float(t[-1])) if times is None else times
    fig, axes = plt.subplots(2, 1, figsize=(7.0, 4.4), sharex=True)
    series = [
        (axes[0], np.asarray(trace["swarm_light"])[0], np.asarray(trace["group_light"])[0], "light l_t (0–255)"),
        (axes[1], np.asarray(trace["order"])[0], np.asarray(trace["group_order"])[0], "order Φ_t"),
    ]
    counts = np.asarray(trace.get("counts", [0, 0]))
    for ax, swarm, groups, label in series:
        for k in range(groups.shape[1]):
            if k < len(counts) and counts[k] == 0:
                continue
            ax.plot(t, groups[:, k], color=style.group_colour(k), lw=0.9, alpha=0.9, label=f"group {k}")
        ax.plot(t, swarm, color=style.SWARM_COLOUR, lw=1.2, label="swarm")
        for i, s in enumerate(times):
            ax.axvline(s, color="0.4", ls=":", lw=0.9)
            if ax is axes[0]:
                ax.text(s, 1.0, str(i + 1), transform=ax.get_xaxis_transform(), ha="center", va="bottom", fontsize=7)
        ax.set_ylabel(label)
    axes[0].legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=7)
    axes[1].set_xlabel("time (s)")
    axes[1].set_ylim(0, 1.02)
    paths = style.save(fig, stem)
    plt.close(fig)
    return paths


def snapshot_strip(trace: dict, times: list[float], stem) -> list[Path]:
    """Figure 6 through the viewer's snapshots (field, oriented robots coloured by group, source)."""
    from hetswarm.report.snapshots import plot_snapshots

    return list(plot_snapshots(trace, times, stem))


def fixed_vs_adaptive(rows: list[dict], key: str, summary, stem, title: str, paper_values=None) -> list[Path]:
    """Per condition, fixed 1:1 vs adaptive (each regulator): box plots, means marked, significance stars;
    the paper's means (§10, `paper_values` keyed like `key`) crossed in, for the conditions it has.

    The conditions sit at evenly spaced positions labelled by N or arena: any number of swarm sizes,
    10 … 1000 as readable as 10, 20, 50 (§8.5, `validate --sizes`)."""
    import matplotlib.pyplot as plt

    from hetswarm.experiments.stats import stars
    from hetswarm.experiments.summaries import regulator_labels

    style.apply()
    keys = list(dict.fromkeys(r[key] for r in rows))
    if key == "n_robots":
        keys.sort()  # ascending N, categorical: the sizes' spacing is in their labels
    variants = [("fixed", "")] + [("adaptive", label) for label in regulator_labels(rows)]
    labels = [label for _, label in variants[1:]]
    paper_regulator = "paper" if "paper" in labels else labels[0] if labels else None  # §8.4: the paper's own
    paper_values = paper_values or {}
    # not the groups' green and red: blue for fixed, then orange, sky blue, purple for the regulators
    colours = (style.GROUP_COLOURS[2], style.GROUP_COLOURS[3], style.GROUP_COLOURS[5], style.GROUP_COLOURS[4])
    width = 0.8 / len(variants)
    fig, ax = plt.subplots(figsize=(min(16.0, 1.2 * len(keys) * len(variants) / 2 + 2.0), 3.3))
    for i, k in enumerate(keys):
        for j, (ctrl, label) in enumerate(variants):
            x = np.array(
                [r["fitness"] for r in rows if r[key] == k and r["controller"] == ctrl and r["regulator"] == label]
            )
            if x.size == 0:
                continue
            pos = i - 0.4 + width * (j + 0.5)
            ax.boxplot(
                x,
                positions=[pos],
                widths=width * 0.85,
                patch_artist=True,
                showfliers=True,
                boxprops={"facecolor": colours[j % len(colours)], "alpha": 0.6},
                medianprops={"color": "black"},
                flierprops={"markersize": 2},
            )
            ax.plot(pos, x.mean(), marker="D", color="black", markersize=4, zorder=3)
            if k in paper_values and (ctrl == "fixed" or label == paper_regulator):
                ref = paper_values[k][0 if ctrl == "fixed" else 1][0]  # (fixed, adaptive, p): (mean, sd)
                ax.plot(pos, ref, marker="x", color="#D55E00", markersize=6, mew=1.5, zorder=4)
            if ctrl == "adaptive":
                p = summary.facts.get(label, {}).get(k, {}).get("p", math.nan)
                ax.text(pos, 1.0, stars(p), transform=ax.get_xaxis_transform(), ha="center", va="bottom", fontsize=8)
    ax.set_xticks(range(len(keys)), [f"N = {k}" if key == "n_robots" else str(k) for k in keys])
    ax.set_xlim(-0.6, len(keys) - 0.4)
    if key == "n_robots":
        ax.set_xlabel("swarm size N (evenly spaced categories, not to scale)")
    ax.set_ylabel("fitness")
    ax.set_title(title + " (stars: adaptive vs fixed)", fontsize=9, pad=16)
    handles = [plt.Rectangle((0, 0), 1, 1, color=colours[j % len(colours)], alpha=0.6) for j in range(len(variants))]
    handles.append(plt.Line2D([], [], marker="D", color="black", ls="", markersize=4))
    names = ["fixed 1:1"] + [f"adaptive ({label})" for _, label in variants[1:]] + ["mean"]
    if any(k in paper_values for k in keys):
        handles.append(plt.Line2D([], [], marker="x", color="#D55E00", ls="", markersize=6, mew=1.5))
        names.append("paper's mean")
    ax.legend(handles, names, loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=7)
    paths = style.save(fig, stem)
    plt.close(fig)
    return paths


def period_sweep(summary, stem) -> list[Path]:
    """Mean fitness ± sd against the regulator period (§8.4)."""
    import matplotlib.pyplot as plt

    style.apply()
    f = summary.facts
    fig, ax = plt.subplots(figsize=(4.6, 3.0))
    ax.errorbar(
        f["periods"],
        f["means"],
        yerr=np.nan_to_num(np.asarray(f["sds"], dtype=float)),
        marker="o",
        color=style.GROUP_COLOURS[2],
        capsize=3,
    )
    ax.set_xscale("log")
    ax.set_xticks(f["periods"], [f"{p:g}" for p in f["periods"]])
    ax.set_xlabel("regulator period (s)")
    ax.set_ylabel("fitness (mean ± sd)")
    paths = style.save(fig, stem)
    plt.close(fig)
    return paths


def make_figures(val: ValidationDirectory) -> list[Path]:
    """Every figure whose data is in the opened validation directory, into VAL/figures."""
    from hetswarm.experiments import paper, summaries

    figs = val.path / "figures"
    figs.mkdir(exist_ok=True)
    paths: list[Path] = []
    trace = val.trace
    if trace is not None:
        times = snapshot_times(float(np.asarray(trace["metric_time"])[-1]))
        paths += retest_figure(trace, figs / "retest", times)
        paths += snapshot_strip(trace, times, figs / "snapshots")
    rows = val.rows("ratios")
    if rows:
        paths += ratio_heatmap(summaries.ratios(rows), figs / "ratios")
    rows = val.rows("periods")
    if rows:
        paths += period_sweep(summaries.periods(rows), figs / "periods")
    for exp, key, title, reference in (
        ("scalability", "n_robots", "Scalability: fixed 1:1 vs adaptive", paper.SCALABILITY),
        ("robustness", "arena", "Robustness: fixed 1:1 vs adaptive", paper.ROBUSTNESS),
    ):
        rows = val.rows(exp)
        if rows:
            paths += fixed_vs_adaptive(rows, key, getattr(summaries, exp)(rows), figs / exp, title, reference)
    return paths
