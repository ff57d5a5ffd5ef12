"""The figure of `hetswarm bench --scaling`: cost per robot-control-period against N, and throughput
against the number of threads (docs/performance.md)."""

from __future__ import annotations

import io


def _colour(i: int) -> str:
    from hetswarm.report import style

    return style.GROUP_COLOURS[(i + 2) % len(style.GROUP_COLOURS)]  # not the groups' green and red


def scaling_png(report: dict) -> bytes:
    """PNG bytes of the two panels of a `run_scaling` report (nothing is written here)."""
    from hetswarm.report import style

    style.apply()
    import matplotlib.pyplot as plt

    points, threads, sizes = report["points"], report["threads"], sorted(report["sizes"])
    reference = report["reference_robots"]
    fig, (cost, rate) = plt.subplots(1, 2, figsize=(9.0, 3.6), constrained_layout=True)
    for i, t in enumerate(threads):
        mine = sorted((p for p in points if p["threads"] == t), key=lambda p: p["robots"])
        label = f"{t} thread{'s' if t > 1 else ''}"
        cost.plot([p["robots"] for p in mine], [p["ns_per_rcp"] for p in mine], "o-", color=_colour(i), label=label)
        base = [p["ns_per_rcp"] for p in mine if p["robots"] == reference]
        if base:  # docs/performance.md's target: at N = 1000 at most 2× the cost at N = 20
            cost.axhline(2.0 * base[0], color=_colour(i), linestyle="--", linewidth=0.8, label=f"2× N = {reference}")
    cost.set_xscale("log")
    cost.set_xticks(sizes, [f"{n:,}" for n in sizes], minor=False)
    cost.set_xticks([], minor=True)
    cost.set_xlabel("robots N (same density: the spawn box grows with √N)")
    cost.set_ylabel("ns per robot-control-period")
    cost.set_ylim(bottom=0)
    cost.set_title(f"Kernel cost, {report['duration']:g} s episodes")
    cost.legend(fontsize=8)
    for i, n in enumerate(sizes):
        mine = sorted((p for p in points if p["robots"] == n), key=lambda p: p["threads"])
        rate.plot(
            [p["threads"] for p in mine],
            [p["rcp_per_second"] / 1e6 for p in mine],
            "o-",
            color=plt.get_cmap("viridis")(i / max(1, len(sizes) - 1)),
            label=f"N = {n:,}",
        )
    rate.set_xticks(threads)
    rate.set_xlabel("numba threads")
    rate.set_ylabel("M robot-control-periods / s")
    rate.set_ylim(bottom=0)
    rate.set_title("Kernel throughput")
    rate.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    plt.close(fig)
    return buf.getvalue()
