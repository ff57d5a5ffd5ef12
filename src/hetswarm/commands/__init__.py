"""The command layer: each module registers its `hetswarm` commands on the CLI's app (`register(app)`).

This is the top layer (docs/architecture.md): a command turns its options into the objects of the
layers below (a config, a study of hetswarm.studies) and their progress into printed lines. Work
that spans layers is a study's, not a command's, and no command module imports another: an option
that several commands share is defined here.
"""

from __future__ import annotations

import typer


def dask_timeout_option():
    """--dask-timeout, the same for every command that takes --dask (docs/reliability.md, "Dask faults")."""
    from hetswarm.evolve.dask_watch import DEFAULT_TIMEOUT

    return typer.Option(
        DEFAULT_TIMEOUT,
        "--dask-timeout",
        metavar="SECONDS",
        help="With --dask: stop (finished generations kept) after this long without a Dask worker or an answer "
        "from the scheduler; the scheduler must answer within 10 s (or this, if shorter) at the start.",
    )
