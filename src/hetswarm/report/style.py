"""One look for every figure: colour-blind-safe colours, group 0 green and group 1 red (paper)."""

from __future__ import annotations

# Okabe–Ito palette (colour-blind safe); green and vermillion-red for the paper's two groups
GROUP_COLOURS = ("#009E73", "#D55E00", "#0072B2", "#E69F00", "#CC79A7", "#56B4E9", "#F0E442")
SWARM_COLOUR = "#000000"
FIELD_CMAP = "cividis"


def group_colour(k: int) -> str:
    """Colour of sub-group k (0 green, 1 red, then the rest of the palette)."""
    return GROUP_COLOURS[k % len(GROUP_COLOURS)]


def apply() -> None:
    """Matplotlib settings shared by all figures (Agg backend: no display needed)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    plt.rcParams.update(
        {
            "figure.dpi": 110,
            "savefig.dpi": 150,
            "savefig.bbox": "tight",
            "font.size": 9,
            "axes.spines.top": False,
            "axes.spines.right": False,
            "axes.grid": True,
            "grid.alpha": 0.3,
            "legend.frameon": False,
            "pdf.fonttype": 42,
        }
    )


def save(fig, stem) -> list:
    """Write `fig` as STEM.png and STEM.pdf (atomically) and return the two paths. The PDF carries
    no creation date, so the same figure is the same bytes on every run (its checksum with it)."""
    import io
    from pathlib import Path

    from hetswarm.io import write_bytes

    stem = Path(stem)
    paths = []
    for ext in ("png", "pdf"):
        buf = io.BytesIO()
        fig.savefig(buf, format=ext, metadata={"CreationDate": None} if ext == "pdf" else None)
        path = stem.with_suffix(f".{ext}")
        write_bytes(path, buf.getvalue())
        paths.append(path)
    return paths
