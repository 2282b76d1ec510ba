"""Jobs: asynchronous simulations with progress, cancellation, sweeps and results that survive a restart,
run on a Dask distributed cluster (docs/jobs.md).

:class:`~service.app.jobs.manager.JobService` is the whole of it for the HTTP layer; :mod:`store` keeps
the records (SQLite) and result files, :mod:`kinds` maps a job kind to the synchronous function it runs,
:mod:`tiles` splits a capture into ranges of integrator tiles, :mod:`cluster` talks to Dask,
:mod:`tasks` holds what the workers run and :mod:`slots` bounds the synchronous requests.
"""

from service.app.jobs.errors import JobNotFound, ResultUnavailable, ServiceBusy
from service.app.jobs.kinds import KINDS, preflight
from service.app.jobs.manager import JobService
from service.app.jobs.slots import Slots
from service.app.jobs.tiles import Cancelled, CancelToken, TiledIntegrator, local_map

__all__ = [
    "KINDS",
    "CancelToken",
    "Cancelled",
    "JobNotFound",
    "JobService",
    "ResultUnavailable",
    "ServiceBusy",
    "Slots",
    "TiledIntegrator",
    "local_map",
    "preflight",
]
