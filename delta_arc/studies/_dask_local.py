"""A Dask scheduler and worker that start no HTTP server: the local cluster binds only its comms.

Dask starts an HTTP server in every scheduler and worker, dashboard or not
(``dashboard_address=None`` does not stop it, dask/distributed#7207, #8136), and no setting turns
it off: with the routes emptied it still listens. These subclasses skip it, so the local cluster
of the sweeps and studies listens only on its TLS comm ports. Imported only with Dask installed.
"""

from __future__ import annotations

from typing import Any

import distributed


class NoHttpScheduler(distributed.Scheduler):
    """A `distributed.Scheduler` that listens on its comm address only."""

    def start_http_server(self, *args: Any, **kwargs: Any) -> None:
        """Starts nothing (the local cluster serves no dashboard and no health route)."""


class NoHttpWorker(distributed.Worker):
    """A `distributed.Worker` that listens on its comm address only."""

    def start_http_server(self, *args: Any, **kwargs: Any) -> None:
        """Starts nothing (the local cluster serves no dashboard and no health route)."""
