"""Dask preload for the worker processes of `--dask local:N`: Ctrl-C is the client's to handle.

A terminal's Ctrl-C reaches every process of the group; the workers ignore it, and the client
(`hetswarm evolve`) cancels their work and closes the cluster, so the user sees one line.
"""

from __future__ import annotations

import signal


def dask_setup(worker) -> None:  # called by distributed in each worker process
    signal.signal(signal.SIGINT, signal.SIG_IGN)
