"""Defects the real image test (tests/docker/check_image.py) found, pinned in the default suite."""

from service.app.jobs.manager import JobService
from service.app.settings import Settings
from service.engine.limits import Limits


def test_job_limits_sent_to_workers_are_exactly_the_engine_limits(tmp_path):
    # The app hands JobService its Settings (a Limits subclass) as the limits; run_task rebuilt them on the
    # worker with Limits(**limits.model_dump()), which refused every settings field (extra="forbid"): every
    # job that runs as one task (displays, retina, 3-D scenes) failed through the HTTP API.
    settings = Settings(data_dir=str(tmp_path))
    service = JobService(settings, settings)
    try:
        assert type(service.limits) is Limits
        assert Limits(**service.limits.model_dump()) == settings.limits()
    finally:
        service.close(timeout_s=1)
