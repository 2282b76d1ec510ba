"""Contract of the job API (/v1/jobs) against the real thing: the HTTP app, a real SQLite file and a real Dask
LocalCluster of worker processes (one per session, tests/jobs_support.py).  Every endpoint and state
transition: queued → running → succeeded | failed | cancelled, deletion, idempotency and result reuse,
sweeps, retention, the full queue and busy slots (503), large synchronous requests turned into jobs,
recovery of the records after a crash, and the server-sent events."""

from __future__ import annotations

import copy
import json
import os
import sqlite3
import time

from jobs_support import CAPTURE, DISPLAY, SLOW_CAPTURE, TERMINAL, capture, wait_for, without_timing

from service.engine.limits import Limits


def test_submit_poll_fetch_byte_identical(make_jobs_app, assert_problem):
    client, _ = make_jobs_app()
    body = capture(rows=640, columns=640)  # 6.5 M samples: split into tile tasks (more than 8 tiles' worth)
    r = client.post("/v1/jobs", json={"kind": "capture", "request": body})
    assert r.status_code == 202, r.text
    job = r.json()
    assert r.headers["location"] == f"/v1/jobs/{job['id']}"
    assert job["state"] in ("queued", "running")
    done = wait_for(client, job["id"])
    assert done["state"] == "succeeded", done
    p = done["progress"]
    assert p["fraction"] == 1.0 and p["tiles_done"] == p["tiles"] > 8
    assert p["samples_done"] == 640 * 640 * 16
    assert done["plan"]["samples_per_pixel"] == 16 and done["timings_s"]["job_s"] > 0
    assert done["result"]["status"] == "stored" and len(done["result"]["sha256"]) == 64
    assert done["started_s"] >= done["created_s"] and done["finished_s"] >= done["started_s"]
    # the same bytes as the synchronous endpoint (JSON: apart from its wall times)
    for fmt in ("exr", "png"):
        mine = client.get(f"/v1/jobs/{job['id']}/result?format={fmt}")
        assert mine.status_code == 200 and mine.headers["content-type"].startswith("image/")
        assert mine.content == client.post(f"/v1/captures?format={fmt}", json=body).content, fmt
    # a small capture runs whole on one worker: the same bytes too
    small = wait_for(client, client.post("/v1/jobs", json={"kind": "capture", "request": CAPTURE}).json()["id"])
    assert small["state"] == "succeeded" and small["progress"]["fraction"] == 1.0 and "tiles" not in small["progress"]
    mine = client.get(f"/v1/jobs/{small['id']}/result").json()
    sync = client.post("/v1/captures", json=CAPTURE).json()
    assert without_timing(mine) == without_timing(sync)
    assert small["summary"]["mean"] == np_mean(sync["mean"])
    assert small["summary"]["estimated_rmse"] == sync["estimated_rmse"]


def np_mean(rows):
    import numpy as np

    return float(np.nanmean(np.asarray(rows, dtype=np.float64)))


def test_other_kinds_run_as_one_task_on_a_worker(make_jobs_app):
    client, _ = make_jobs_app()
    r = client.post("/v1/jobs", json={"kind": "display", "request": DISPLAY})
    assert r.status_code == 202, r.text
    done = wait_for(client, r.json()["id"])
    assert done["state"] == "succeeded", done
    mine = client.get(f"/v1/jobs/{done['id']}/result?format=exr").content
    assert mine == client.post("/v1/displays?format=exr", json=DISPLAY).content
    mosaic = {"field_deg": [0.1, 0.1], "seed": 1}
    r = client.post("/v1/jobs", json={"kind": "mosaic", "request": mosaic})
    done = wait_for(client, r.json()["id"])
    assert done["state"] == "succeeded", done
    assert client.get(f"/v1/jobs/{done['id']}/result").content == client.post("/v1/retina/mosaics", json=mosaic).content
    r = client.get(f"/v1/jobs/{done['id']}/result?format=exr")
    assert r.status_code == 422 and r.json()["detail"][0]["field"] == "format"


def test_validated_and_cost_checked_before_queueing(make_jobs_app, assert_problem):
    client, jobs = make_jobs_app(limits=Limits(max_samples=10_000))
    bad = capture(rows=0)
    assert_problem(client.post("/v1/jobs", json={"kind": "capture", "request": bad}), 422, "request.sensor.rows")
    r = client.post("/v1/jobs", json={"kind": "capture", "request": CAPTURE})  # 64·64·16 samples > 10 000
    assert_problem(r, 413, "request.sampling.samples_per_pixel")
    r = client.post("/v1/jobs", json={"kind": "teleport", "request": {}})
    assert r.status_code == 422
    assert client.get("/v1/jobs").json() == {"jobs": [], "next_cursor": None}  # nothing was queued
    assert jobs.store.count("queued") == 0


def test_every_kind_is_cost_checked_before_queueing(make_jobs_app, assert_problem):
    """Characterizations, 3-D scenes, patterns, and sweeps of them: refused with the synchronous endpoint's
    413/422 naming the field before anything is queued."""
    client, jobs = make_jobs_app(limits=Limits(max_samples=10_000, max_pattern_points=1000))
    char = {"sensor": {"preset": "imx174"}, "seed": 1}  # the default ROI × frames: far over 10 000
    assert_problem(client.post("/v1/jobs", json={"kind": "characterize", "request": char}), 413, "request.roi_rows")
    sweep = {
        "kind": "characterize",
        "request": {**char, "roi_rows": 4, "roi_columns": 4},
        "sweep": {"steps": [10, 200]},
    }
    r = client.post("/v1/jobs", json=sweep)  # the first child fits, the second does not
    assert_problem(r, 413, "request.roi_rows")
    assert "sweep child" in r.json()["detail"][0]["message"]
    three_d = {**capture(rows=8, columns=8), "scene": {"kind": "mitsuba", "builtin": "cornell_box"}}
    assert_problem(client.post("/v1/jobs", json={"kind": "capture", "request": three_d}), 422, "request.optics")
    posed = {**capture(rows=8, columns=8), "camera": {"origin": [0, 0, 1], "target": [0, 0, 0], "up": [0, 1, 0]}}
    assert_problem(client.post("/v1/jobs", json={"kind": "capture", "request": posed}), 422, "request.camera")
    pattern = {"sampler": "poisson_disk", "count": 5000}
    assert_problem(client.post("/v1/jobs", json={"kind": "pattern", "request": pattern}), 413, "request.count")
    r = client.post("/v1/jobs", json={"kind": "pattern", "request": {"sampler": "jittered", "grid": [40, 40]}})
    assert_problem(r, 413, "request.grid")
    assert client.get("/v1/jobs").json() == {"jobs": [], "next_cursor": None}  # nothing was queued
    # what fits is queued and runs
    small = {**char, "roi_rows": 4, "roi_columns": 4, "steps": 10}
    r = client.post("/v1/jobs", json={"kind": "characterize", "request": small})
    assert r.status_code == 202, r.text
    assert wait_for(client, r.json()["id"])["state"] == "succeeded"


def test_a_job_run_whole_on_a_worker_reports_its_progress(make_jobs_app):
    """A display (one task on a worker) reports the progress of its integrations as it runs: fractions that
    never go back, and the tiles its worker integrated, kept in the finished job's progress."""
    client, _ = make_jobs_app(limits=Limits(tile_samples=4096))  # small tiles: many ranges, many reports
    body = {
        "image": {"values": [[0, 128, 30], [255, 64, 90]], "dtype": "uint8", "encoding": "srgb"},
        "display": {"kind": "crt", "mask": "shadow_mask"},
        "oversampling": 12,
        "time_slices_s": [0.001],
        "sampling": {"samples_per_pixel": 16, "seed": 2},
    }
    r = client.post("/v1/jobs", json={"kind": "display", "request": body})
    assert r.status_code == 202, r.text
    seen = []
    while True:
        view = client.get(f"/v1/jobs/{r.json()['id']}").json()
        seen.append(view["progress"].get("fraction", 0.0))
        if view["state"] in TERMINAL:
            break
        time.sleep(0.02)
    assert view["state"] == "succeeded", view
    assert seen == sorted(seen) and seen[-1] == 1.0
    p = view["progress"]
    assert p["integrations"] == 2 and p["integration"] == 2  # the frame average, then the time slice
    assert p["tiles"] > 1 and p["tiles_done"] == p["tiles"] and p["samples_done"] > 0


def test_failed_job_keeps_its_error_body(make_jobs_app):
    # a mosaic whose f_max is over the spectrum limit passes the cone count check and fails when it runs
    client, _ = make_jobs_app(limits=Limits(max_spectrum_terms=100))
    r = client.post("/v1/jobs", json={"kind": "mosaic", "request": {"field_deg": [0.1, 0.1], "f_max": 4096}})
    done = wait_for(client, r.json()["id"])
    assert done["state"] == "failed", done
    assert done["error"]["status"] == 413 and done["error"]["detail"][0]["field"] == "f_max"
    r = client.get(f"/v1/jobs/{done['id']}/result")
    assert r.status_code == 409


def test_list_paginates_and_filters(make_jobs_app):
    client, _ = make_jobs_app()
    ids = [
        client.post("/v1/jobs", json={"kind": "capture", "request": capture(rows=8 + i)}).json()["id"] for i in range(5)
    ]
    for i in ids:
        wait_for(client, i)
    seen, cursor = [], None
    while True:
        page = client.get("/v1/jobs", params={"limit": 2, **({"cursor": cursor} if cursor else {})}).json()
        assert len(page["jobs"]) <= 2
        seen += [j["id"] for j in page["jobs"]]
        cursor = page["next_cursor"]
        if cursor is None:
            break
    assert seen == ids
    assert [j["id"] for j in client.get("/v1/jobs?state=succeeded&limit=100").json()["jobs"]] == ids
    assert client.get("/v1/jobs?state=running").json()["jobs"] == []
    assert client.get("/v1/jobs?state=bogus").status_code == 422
    assert client.get("/v1/jobs?cursor=xyz").status_code == 422


def test_cancel_running_and_queued_then_delete(make_jobs_app):
    client, jobs = make_jobs_app(max_running_jobs=1)
    slow = client.post("/v1/jobs", json={"kind": "capture", "request": SLOW_CAPTURE}).json()
    queued = client.post("/v1/jobs", json={"kind": "capture", "request": capture(rows=9)}).json()
    running = wait_for(client, slow["id"], ("running",))
    assert running["state"] == "running"
    r = client.delete(f"/v1/jobs/{queued['id']}")
    assert r.status_code == 202 and r.json()["state"] == "cancelled"
    t0 = time.monotonic()
    r = client.delete(f"/v1/jobs/{slow['id']}")
    assert r.status_code == 202
    done = wait_for(client, slow["id"], timeout_s=30)
    stopped_s = time.monotonic() - t0
    assert done["state"] == "cancelled", done
    assert done["progress"].get("fraction", 0) < 1.0
    assert stopped_s < 10, stopped_s  # stops within a range of tiles (a tile is well under a second here)
    assert client.get(f"/v1/jobs/{slow['id']}/result").status_code == 409
    # a finished job is deleted with its result
    assert client.delete(f"/v1/jobs/{slow['id']}").status_code == 204
    assert client.get(f"/v1/jobs/{slow['id']}").status_code == 404
    assert client.delete(f"/v1/jobs/{slow['id']}").status_code == 404
    assert client.get("/v1/jobs/nope").status_code == 404


def test_idempotency_key_and_result_reuse(make_jobs_app):
    client, jobs = make_jobs_app()
    sub = {"kind": "capture", "request": capture(rows=10)}
    a = client.post("/v1/jobs", json=sub, headers={"Idempotency-Key": "k-1"})
    b = client.post("/v1/jobs", json=sub, headers={"Idempotency-Key": "k-1"})
    assert a.status_code == 202 and b.status_code == 200 and a.json()["id"] == b.json()["id"]
    other = client.post(
        "/v1/jobs", json={"kind": "capture", "request": capture(rows=11)}, headers={"Idempotency-Key": "k-1"}
    )
    assert other.status_code == 422 and other.json()["detail"][0]["field"] == "Idempotency-Key"
    first = wait_for(client, a.json()["id"])
    # the same canonical request (defaults spelled out) and seed: the stored result is reused, and said so
    spelled = copy.deepcopy(sub)
    spelled["request"]["sampling"]["replicates"] = None
    c = client.post("/v1/jobs", json=spelled).json()
    assert c["state"] == "succeeded" and c["reused_from"] == first["id"], c
    assert (
        client.get(f"/v1/jobs/{c['id']}/result?format=exr").content
        == client.get(f"/v1/jobs/{first['id']}/result?format=exr").content
    )
    # another seed is another request; reuse=false recomputes
    seeded = copy.deepcopy(sub)
    seeded["request"]["sampling"]["seed"] = 2
    assert client.post("/v1/jobs", json=seeded).json()["reused_from"] is None
    fresh = client.post("/v1/jobs", json={**sub, "reuse": False}).json()
    assert fresh["reused_from"] is None and wait_for(client, fresh["id"])["state"] == "succeeded"
    # deleting the original keeps the file the reusing job points at
    assert client.delete(f"/v1/jobs/{first['id']}").status_code == 204
    assert client.get(f"/v1/jobs/{c['id']}/result?format=exr").status_code == 200


def test_sweep_expands_runs_and_tabulates(make_jobs_app, assert_problem):
    client, _ = make_jobs_app()
    sweep = {"sensor.pitch_m": [3e-6, 5e-6, 7e-6], "sampling.samples_per_pixel": [4, 16]}
    r = client.post("/v1/jobs", json={"kind": "capture", "request": CAPTURE, "sweep": sweep})
    assert r.status_code == 202, r.text
    parent = r.json()
    assert parent["sweep"]["children"] == 6 and len(parent["children"]) == 6
    done = wait_for(client, parent["id"])
    assert done["state"] == "succeeded", done
    assert done["progress"]["fraction"] == 1.0 and done["progress"]["children"]["succeeded"] == 6
    params = [c["parameters"] for c in done["children"]]
    assert params[0] == {"sensor.pitch_m": 3e-6, "sampling.samples_per_pixel": 4}
    assert {(p["sensor.pitch_m"], p["sampling.samples_per_pixel"]) for p in params} == {
        (a, b) for a in sweep["sensor.pitch_m"] for b in sweep["sampling.samples_per_pixel"]
    }
    for child in done["children"]:
        s = child["summary"]
        assert s["mean"] is not None and s["estimated_rmse"] > 0 and s["timing_s"] > 0
        one = copy.deepcopy(CAPTURE)
        one["sensor"]["pitch_m"] = child["parameters"]["sensor.pitch_m"]
        one["sampling"]["samples_per_pixel"] = child["parameters"]["sampling.samples_per_pixel"]
        sync = client.post("/v1/captures?format=exr", json=one).content
        assert client.get(f"/v1/jobs/{child['id']}/result?format=exr").content == sync
    # more samples, smaller error: the table is the figures of each child
    by = {
        (c["parameters"]["sensor.pitch_m"], c["parameters"]["sampling.samples_per_pixel"]): c["summary"]
        for c in done["children"]
    }
    assert by[(5e-6, 16)]["estimated_rmse"] < by[(5e-6, 4)]["estimated_rmse"]
    assert client.get(f"/v1/jobs/{parent['id']}/result").status_code == 409
    # the whole sweep is checked first: a bad child or too many children queue nothing
    r = client.post("/v1/jobs", json={"kind": "capture", "request": CAPTURE, "sweep": {"sensor.rows": [8, 0]}})
    assert_problem(r, 422, "request.sensor.rows")
    big = {"sensor.rows": list(range(8, 48)), "sensor.columns": list(range(8, 40))}  # 1280 > 1024
    assert_problem(client.post("/v1/jobs", json={"kind": "capture", "request": CAPTURE, "sweep": big}), 413, "sweep")
    assert client.delete(f"/v1/jobs/{parent['id']}").status_code == 204
    assert client.get(f"/v1/jobs/{done['children'][0]['id']}").status_code == 404


def test_small_sweep_children_run_in_batches_with_their_own_bytes(make_jobs_app):
    """Small children share Dask tasks (a batch each, docs/jobs.md), yet each has its own record, summary and
    result, byte-identical to the synchronous endpoint's, and a display sweep batches the same way."""
    client, _ = make_jobs_app()
    pitches = [3e-6 + 2e-7 * i for i in range(12)]
    r = client.post("/v1/jobs", json={"kind": "capture", "request": CAPTURE, "sweep": {"sensor.pitch_m": pitches}})
    done = wait_for(client, r.json()["id"])
    assert done["state"] == "succeeded" and done["progress"]["children"]["succeeded"] == 12, done
    views = [client.get(f"/v1/jobs/{c['id']}").json() for c in done["children"]]
    batch_sizes = [v["progress"].get("batch_jobs", 1) for v in views]
    assert max(batch_sizes) > 1, batch_sizes  # 12 children on 2 workers: 2 batches of 6
    assert len({v["result"]["sha256"] for v in views}) == 12  # one result each
    for v in views[:: max(1, len(views) // 4)]:
        one = capture(pitch_m=v["parameters"]["sensor.pitch_m"])
        assert (
            client.get(f"/v1/jobs/{v['id']}/result?format=exr").content
            == client.post("/v1/captures?format=exr", json=one).content
        )
        sync = client.post("/v1/captures", json=one).json()
        assert without_timing(client.get(f"/v1/jobs/{v['id']}/result?format=json").json()) == without_timing(sync)
    r = client.post(
        "/v1/jobs", json={"kind": "display", "request": DISPLAY, "sweep": {"oversampling": [2, 3, 4, 5, 6]}}
    )
    done = wait_for(client, r.json()["id"])
    assert done["state"] == "succeeded", done
    for c in done["children"]:
        one = dict(DISPLAY, oversampling=c["parameters"]["oversampling"])
        sync = client.post("/v1/displays?format=exr", json=one).content
        assert client.get(f"/v1/jobs/{c['id']}/result?format=exr").content == sync


def test_cancelling_a_sweep_stops_its_running_batch(make_jobs_app):
    """DELETE of a sweep whose small children are running in a batch: every child ends cancelled or
    succeeded (none left running), the parent is cancelled, and the restarted worker runs the next job."""
    client, _ = make_jobs_app()
    body = capture(rows=256, columns=256)  # 2^20 samples: a small child, some 50 ms
    pitches = [3e-6 + 1e-7 * i for i in range(16)]
    parent = client.post("/v1/jobs", json={"kind": "capture", "request": body, "sweep": {"sensor.pitch_m": pitches}})
    parent = parent.json()
    end = time.monotonic() + 60
    while time.monotonic() < end:
        view = client.get(f"/v1/jobs/{parent['id']}").json()
        if view["progress"]["children"]["running"] > 1:
            break
        time.sleep(0.005)
    assert view["progress"]["children"]["running"] > 1, view  # a batch is running
    r = client.delete(f"/v1/jobs/{parent['id']}")
    assert r.status_code == 202
    done = wait_for(client, parent["id"], timeout_s=60)
    assert done["state"] == "cancelled", done
    states = [c["state"] for c in done["children"]]
    assert set(states) <= {"cancelled", "succeeded"} and "cancelled" in states, states
    for c in done["children"]:
        if c["state"] == "cancelled":
            assert client.get(f"/v1/jobs/{c['id']}/result").status_code == 409
    after = client.post("/v1/jobs", json={"kind": "capture", "request": CAPTURE}).json()
    assert wait_for(client, after["id"], timeout_s=60)["state"] == "succeeded"


def test_full_queue_is_503_with_retry_after(make_jobs_app, assert_problem):
    client, _ = make_jobs_app(max_running_jobs=1, max_queued_jobs=1)
    sub = {"kind": "capture", "request": SLOW_CAPTURE, "reuse": False}
    responses = [client.post("/v1/jobs", json=sub) for _ in range(4)]  # one runs (seconds), one waits, then full
    assert responses[0].status_code == 202
    busy = [r for r in responses if r.status_code == 503]
    assert busy, [r.status_code for r in responses]
    assert_problem(busy[0], 503, "queue")
    assert int(busy[0].headers["retry-after"]) >= 1
    for j in client.get("/v1/jobs").json()["jobs"]:
        client.delete(f"/v1/jobs/{j['id']}")


def test_busy_slots_are_503_not_a_blocked_thread(make_jobs_app, assert_problem):
    client, _ = make_jobs_app(max_concurrent=1, slot_wait_s=0.2)
    slots = client.app.state.slots
    with slots:  # the one slot is taken
        t0 = time.monotonic()
        r = client.post("/v1/captures", json=capture(rows=8))
        waited = time.monotonic() - t0
    assert_problem(r, 503, "slots")
    assert r.headers["retry-after"] and waited < 5
    assert client.post("/v1/captures", json=capture(rows=8)).status_code == 200


def test_large_synchronous_request_becomes_a_job(make_jobs_app, assert_problem):
    client, _ = make_jobs_app(sync_max_samples=10_000)
    r = client.post("/v1/captures?format=exr", json=CAPTURE)  # 65 536 samples
    assert r.status_code == 202, r.text
    job = r.json()
    assert r.headers["location"] == f"/v1/jobs/{job['id']}" and job["kind"] == "capture"
    assert wait_for(client, job["id"])["state"] == "succeeded"
    r = client.post("/v1/captures", json=CAPTURE, headers={"X-Sensorium-Mode": "sync"})
    assert_problem(r, 413, "sync_max_samples")
    assert client.post("/v1/captures", json=capture(rows=8, columns=8)).status_code == 200  # 1024 samples
    assert_problem(client.post("/v1/captures", json=capture(rows=0)), 422, "sensor.rows")  # errors as before


def test_deadline_fails_a_job(make_jobs_app):
    client, _ = make_jobs_app(job_deadline_s=0.5)
    r = client.post("/v1/jobs", json={"kind": "capture", "request": SLOW_CAPTURE})
    done = wait_for(client, r.json()["id"], timeout_s=60)
    assert done["state"] == "failed", done
    assert "job_deadline_s" in done["error"]["detail"][0]["message"]


def test_retention_by_bytes_and_age(make_jobs_app):
    client, jobs = make_jobs_app()
    ids = [
        client.post("/v1/jobs", json={"kind": "capture", "request": capture(rows=12 + i)}).json()["id"]
        for i in range(3)
    ]
    views = sorted((wait_for(client, i) for i in ids), key=lambda v: v["finished_s"])
    oldest, *newer = [v["id"] for v in views]
    object.__setattr__(jobs.settings, "retention_max_bytes", sum(v["result"]["bytes"] for v in views[1:]))
    # a runner applies retention as it finishes, so the eviction may already have been made by it: check the state
    jobs.apply_retention()
    assert client.get(f"/v1/jobs/{oldest}").json()["result"]["status"] == "evicted"  # the oldest went first
    assert client.get(f"/v1/jobs/{oldest}/result").status_code == 410
    assert client.get(f"/v1/jobs/{newer[1]}/result").status_code == 200
    assert jobs.results.names() == set(newer)
    object.__setattr__(jobs.settings, "retention_age_s", 1e-3)
    time.sleep(0.01)
    assert jobs.apply_retention()["deleted"] == 3
    assert client.get(f"/v1/jobs/{newer[1]}").status_code == 404 and jobs.results.names() == set()


def test_records_survive_a_crash(make_jobs_app, tmp_path):
    data = str(tmp_path / "crash")
    client, jobs = make_jobs_app(data_dir=data)
    done = wait_for(client, client.post("/v1/jobs", json={"kind": "capture", "request": CAPTURE}).json()["id"])
    before = client.get(f"/v1/jobs/{done['id']}/result?format=exr").content
    jobs.close(5)
    # what a kill -9 leaves: a job marked running, a half-written temporary, a result file without a record
    db = sqlite3.connect(os.path.join(data, "jobs.sqlite3"))
    assert db.execute("PRAGMA journal_mode").fetchone()[0] == "wal"
    assert db.execute("PRAGMA user_version").fetchone()[0] == 1
    db.execute(
        "INSERT INTO jobs (id, kind, state, request, request_hash, created_s, started_s, attempts) "
        "VALUES ('interrupted', 'capture', 'running', ?, 'h', 0, 0, 1)",
        (json.dumps(done["request"]),),
    )
    db.commit()
    db.close()
    results = os.path.join(data, "results")
    open(os.path.join(results, "interrupted.123.456.tmp"), "wb").write(b"partial")
    open(os.path.join(results, "orphan.result"), "wb").write(b"never recorded")
    client, jobs = make_jobs_app(data_dir=data)
    assert jobs.recovered == {"temporaries_removed": 1, "requeued": 1, "failed": 0}
    assert sorted(os.listdir(results)) == [f"{done['id']}.result"]
    assert client.get(f"/v1/jobs/{done['id']}/result?format=exr").content == before
    again = wait_for(client, "interrupted")
    assert again["state"] == "succeeded" and again["attempts"] == 2
    assert client.get("/v1/jobs/interrupted/result?format=exr").content == before  # seeded: the same bytes
    # a result that fails its hash is lost, never served
    with open(os.path.join(results, f"{done['id']}.result"), "r+b") as f:
        f.seek(100)
        f.write(b"\x00corrupt")
    r = client.get(f"/v1/jobs/{done['id']}/result?format=exr")
    assert r.status_code == 410 and "hash" in r.json()["detail"][0]["message"]
    assert client.get(f"/v1/jobs/{done['id']}").json()["result"]["status"] == "lost"


def test_events_stream_until_finished(make_jobs_app):
    client, _ = make_jobs_app()
    job = client.post("/v1/jobs", json={"kind": "capture", "request": capture(rows=200, columns=200)}).json()
    events = []
    with client.stream("GET", f"/v1/jobs/{job['id']}/events") as r:
        assert r.status_code == 200 and r.headers["content-type"].startswith("text/event-stream")
        name = None
        for line in r.iter_lines():
            if line.startswith("event: "):
                name = line[7:]
            elif line.startswith("data: "):
                events.append((name, json.loads(line[6:])))
    assert events[-1][0] == "end"
    states = [d["state"] for n, d in events if n == "job"]
    assert states[-1] == "succeeded" and set(states) <= {"queued", "running", "succeeded"}
    fractions = [d["progress"].get("fraction", 0) for n, d in events if n == "job"]
    assert fractions == sorted(fractions)
    assert client.get("/v1/jobs/none/events").status_code == 404


def test_health_reports_the_cluster(make_jobs_app):
    client, _ = make_jobs_app()
    wait_for(client, client.post("/v1/jobs", json={"kind": "capture", "request": capture(rows=7)}).json()["id"])
    h = client.get("/v1/health").json()
    assert h["status"] == "ok"
    assert h["jobs"]["cluster"] == "ready" and h["jobs"]["workers"] == 2 and h["jobs"]["queued"] == 0
    assert h["slots"]["total"] >= 1


LENS_CAPTURE = {
    **copy.deepcopy(SLOW_CAPTURE),
    "optics": {"kind": "thin_lens", "focal_length_m": 0.01, "f_number": 2.8, "scene_distance_m": 1.0},
}  # 2048² × 32 spp through a lens: the numpy path, tile by tile, for a minute or more


def test_synchronous_request_stops_at_its_deadline(make_jobs_app, assert_problem):
    client, _ = make_jobs_app(request_deadline_s=0.5, sync_max_samples=1 << 30)
    t0 = time.monotonic()
    r = client.post("/v1/captures?format=exr", json=LENS_CAPTURE)
    assert_problem(r, 503, "request")
    assert "request_deadline_s" in r.json()["detail"][0]["message"]
    assert time.monotonic() - t0 < 15


def test_client_disconnect_stops_a_synchronous_request(make_jobs_app):
    import asyncio

    client, _ = make_jobs_app(sync_max_samples=1 << 30)
    body = json.dumps(LENS_CAPTURE).encode()
    scope = {
        "type": "http", "asgi": {"version": "3.0"}, "http_version": "1.1", "method": "POST", "scheme": "http",
        "path": "/v1/captures", "raw_path": b"/v1/captures", "root_path": "", "query_string": b"format=exr",
        "headers": [(b"content-type", b"application/json"), (b"content-length", str(len(body)).encode())],
        "server": ("127.0.0.1", 8000), "client": ("127.0.0.1", 5000),
    }  # fmt: skip
    sent = []

    async def run():
        messages = [{"type": "http.request", "body": body, "more_body": False}]

        async def receive():
            if messages:
                return messages.pop()
            await asyncio.sleep(0.5)  # the client goes away half a second in
            return {"type": "http.disconnect"}

        async def send(message):
            sent.append(message)

        await client.app(scope, receive, send)

    t0 = time.monotonic()
    asyncio.run(run())
    assert time.monotonic() - t0 < 15
    start = next(m for m in sent if m["type"] == "http.response.start")
    assert start["status"] == 503
    assert b"client disconnected" in b"".join(m.get("body", b"") for m in sent)
