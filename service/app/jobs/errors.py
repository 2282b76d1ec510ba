"""The errors of the job layer: a full queue or busy slots (503 with Retry-After), a job that is not there
(404), a result that is not available (409 while the job is unfinished, 410 when lost or evicted)."""

from __future__ import annotations

from service.engine.errors import InputError

__all__ = ["JobNotFound", "ResultUnavailable", "ServiceBusy"]


class ServiceBusy(InputError):
    """No capacity now: the job queue is full, no simulation slot came free in time, or the service is
    stopping.  HTTP 503 with ``Retry-After: retry_after_s``."""

    status = 503

    def __init__(self, field: str, message: str, retry_after_s: int = 5) -> None:
        super().__init__(field, message)
        self.retry_after_s = int(retry_after_s)


class JobNotFound(InputError):
    """No job with this id (never submitted, deleted, or removed by the retention policy).  HTTP 404."""

    status = 404


class ResultUnavailable(InputError):
    """The job has no result to serve: not finished (409), failed or cancelled (409), or its stored result was
    lost or evicted (410)."""

    def __init__(self, field: str, message: str, status: int = 409) -> None:
        super().__init__(field, message)
        self.status = status
