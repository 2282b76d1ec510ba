# Sensorium as a small cluster from the one image (docs/deployment.md): the HTTP API, a Dask scheduler and two
# Dask workers.  The API submits jobs to the scheduler (SENSORIUM_DASK_SCHEDULER); its job database and stored
# results live in the named volume sensorium-data, mounted at the image's data directory (SENSORIUM_DATA_DIR=/data),
# so they survive `docker compose down` and a re-created container (`docker compose down -v` deletes them).
#   docker compose up -d --build        then   curl -s http://127.0.0.1:8000/v1/health
name: sensorium

x-sensorium: &sensorium
  image: sensorium:latest
  restart: unless-stopped
  init: true                 # signals reach the service, zombies are reaped
  stop_grace_period: 30s     # longer than SENSORIUM_SHUTDOWN_TIMEOUT_S: running jobs reach a checkpoint

services:
  scheduler:
    <<: *sensorium
    build: .
    command: ["scheduler"]
    ports:
      - "127.0.0.1:8787:8787"   # the scheduler's HTTP: /health, /metrics (and the dashboard if bokeh is added)

  worker-1: &worker
    <<: *sensorium
    # worker processes of one thread each, as docs/jobs.md advises (the integrand's Python holds the GIL)
    command: ["worker", "tcp://scheduler:8786", "--nworkers", "${SENSORIUM_WORKER_PROCESSES:-2}", "--nthreads", "1"]
    depends_on:
      scheduler:
        condition: service_healthy

  worker-2: *worker

  api:
    <<: *sensorium
    command: ["api"]
    environment:
      SENSORIUM_DASK_SCHEDULER: tcp://scheduler:8786
      SENSORIUM_DATA_DIR: /data
      SENSORIUM_SHUTDOWN_TIMEOUT_S: "20"
    ports:
      - "8000:8000"
    volumes:
      - sensorium-data:/data
    depends_on:
      scheduler:
        condition: service_healthy

volumes:
  sensorium-data:
