"""Simulation slots for the synchronous endpoints: at most ``count`` at once, and a request that cannot get
one within ``wait_s`` is refused with :class:`~service.app.jobs.errors.ServiceBusy` (503) instead of
blocking a server thread without bound."""

from __future__ import annotations

import threading

from service.app.jobs.errors import ServiceBusy

__all__ = ["Slots"]


class Slots:
    """A context manager: ``with slots: ...`` runs the block in a slot or raises ServiceBusy."""

    def __init__(self, count: int, wait_s: float, retry_after_s: int = 2) -> None:
        self.count = int(count)
        self.wait_s = float(wait_s)
        self.retry_after_s = retry_after_s
        self._sem = threading.BoundedSemaphore(self.count)
        self._lock = threading.Lock()
        self.in_use = 0

    def __enter__(self) -> Slots:
        if not self._sem.acquire(timeout=self.wait_s):
            raise ServiceBusy(
                "slots",
                f"all {self.count} simulation slots stayed busy for {self.wait_s:g} s; retry later, or submit "
                "the request as a job (POST /v1/jobs)",
                self.retry_after_s,
            )
        with self._lock:
            self.in_use += 1
        return self

    def __exit__(self, *exc) -> None:
        with self._lock:
            self.in_use -= 1
        self._sem.release()
