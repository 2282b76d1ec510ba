# Sensorium service image: slim Python on Debian bookworm, non-root, health-checked. One image, three roles
# (docs/deployment.md): the HTTP API (default), a Dask scheduler, a Dask worker.
# Build: docker build -t sensorium .    Run: docker run -p 8000:8000 sensorium
#        docker run sensorium scheduler  |  docker run sensorium worker tcp://scheduler:8786
FROM python:3.11-slim-bookworm

ENV PYTHONDONTWRITEBYTECODE=1 \
    PYTHONUNBUFFERED=1 \
    PIP_NO_CACHE_DIR=1 \
    PIP_DISABLE_PIP_VERSION_CHECK=1

# the non-root user, and the data directory (job database and results; a volume in docker-compose.yml)
RUN useradd --create-home --uid 10001 sensorium \
 && mkdir -p /data \
 && chown sensorium:sensorium /data \
 && chmod 0700 /data
WORKDIR /app

# LLVM 19 for Mitsuba's llvm_ad_spectral variant (3-D scenes; without it the service falls back to
# scalar_spectral) and libatomic1, which Dr.Jit needs and the slim image lacks
RUN apt-get update \
 && apt-get install -y --no-install-recommends libllvm19 libatomic1 \
 && rm -rf /var/lib/apt/lists/* \
 && ln -s "$(ls /usr/lib/*/libLLVM.so.19* | head -n 1)" /usr/local/lib/libLLVM-19-drjit.so
ENV DRJIT_LIBLLVM_PATH=/usr/local/lib/libLLVM-19-drjit.so

# The service's configuration (before the dependencies: a build after a source change repeats only the last
# three steps).  The roles and the health check: docker/entrypoint.sh, docker/healthcheck.py.
ENV SENSORIUM_HOST=0.0.0.0 \
    SENSORIUM_PORT=8000 \
    SENSORIUM_DATA_DIR=/data \
    SENSORIUM_ASSET_DIR=/home/sensorium/assets \
    NUMBA_CACHE_DIR=/var/cache/sensorium/numba
EXPOSE 8000 8786 8787
VOLUME ["/data"]
HEALTHCHECK --interval=30s --timeout=5s --start-period=30s --retries=3 CMD ["sensorium-healthcheck"]
ENTRYPOINT ["sensorium-entrypoint"]
CMD ["api"]

# Dependencies in their own layer, from pyproject.toml alone: editing the source does not reinstall them.
# The requirements ([build-system] requires and [project] dependencies) are read from pyproject.toml.
COPY pyproject.toml ./
RUN python -c "import tomllib; p = tomllib.load(open('pyproject.toml', 'rb')); \
print('\n'.join(p['build-system']['requires'] + p['project']['dependencies']))" > /tmp/requirements.txt \
 && pip install -r /tmp/requirements.txt \
 && rm /tmp/requirements.txt

# The package, the entrypoint (the roles) and the HEALTHCHECK command, from the build context in one layer
# (.dockerignore admits only README.md, LICENSE, pyproject.toml, the four packages and docker/), installed
# without dependency resolution and without download: everything it needs is installed above.  The source
# copy is removed, so every process imports the installed package.  Then the numba kernels are compiled into
# NUMBA_CACHE_DIR (docker/precompile.py), so that the first capture of a container or of a Dask worker does
# not spend about a minute compiling them.
COPY . /src/
RUN pip install --no-deps --no-build-isolation /src \
 && install -m 0755 /src/docker/entrypoint.sh /usr/local/bin/sensorium-entrypoint \
 && install -m 0755 /src/docker/healthcheck.py /usr/local/bin/sensorium-healthcheck \
 && mkdir -p "$NUMBA_CACHE_DIR" \
 && python /src/docker/precompile.py \
 && chown -R sensorium:sensorium "$NUMBA_CACHE_DIR" \
 && rm -rf /src

USER sensorium
