#!/bin/sh
# The image's entrypoint: one image, three roles (docs/deployment.md).
#   api [serve options]        the HTTP service (the default), on $SENSORIUM_HOST:$SENSORIUM_PORT (0.0.0.0:8000)
#   scheduler [dask options]   a Dask scheduler on port 8786, its HTTP (health, metrics) on 8787
#   worker [ADDRESS] [options] a Dask worker of the scheduler at ADDRESS (default $SENSORIUM_DASK_SCHEDULER),
#                              its HTTP (health, metrics) on 8788
#   anything else              run as a command (python, sh, ...)
# Each role writes "ROLE HEALTH-URL" to $SENSORIUM_ROLE_FILE (default /tmp/sensorium-role) for the HEALTHCHECK
# command (sensorium-healthcheck) to probe.
set -eu

role_file="${SENSORIUM_ROLE_FILE:-/tmp/sensorium-role}"

# value of option $1 (--opt V or --opt=V) among the remaining arguments, else $2
option() {
    name=$1 value=$2
    shift 2
    while [ $# -gt 0 ]; do
        case "$1" in
            "$name") [ $# -gt 1 ] && value=$2 ;;
            "$name"=*) value=${1#*=} ;;
        esac
        shift
    done
    printf '%s' "$value"
}

# the port of an address such as :8787, 0.0.0.0:8787 or 8787
port_of() { printf '%s' "${1##*:}"; }

# whether option $1 (--opt V or --opt=V) is among the remaining arguments
has() {
    name=$1
    shift
    for a in "$@"; do
        case "$a" in "$name" | "$name"=*) return 0 ;; esac
    done
    return 1
}

note() { printf '%s %s\n' "$1" "$2" >"$role_file" 2>/dev/null || true; }

role=${1:-api}
[ $# -gt 0 ] && shift

case "$role" in
    api | serve)
        port=$(option --port "${SENSORIUM_PORT:-8000}" "$@")
        note api "http://127.0.0.1:$port/v1/health"
        exec python -m service serve "$@"
        ;;
    scheduler)
        port=$(option --port 8786 "$@")
        http=$(option --dashboard-address :8787 "$@")
        note scheduler "http://127.0.0.1:$(port_of "$http")/health"
        has --port "$@" || set -- --port "$port" "$@"
        has --dashboard-address "$@" || set -- --dashboard-address "$http" "$@"
        exec dask scheduler "$@"
        ;;
    worker)
        address=${SENSORIUM_DASK_SCHEDULER:-}
        case "${1:-}" in
            tcp://* | tls://* | ucx://* | ws://* | wss://* | inproc://*) address=$1; shift ;;
        esac
        if [ -z "$address" ]; then
            echo "sensorium-entrypoint: worker needs the scheduler's address (worker tcp://host:8786, or SENSORIUM_DASK_SCHEDULER)" >&2
            exit 2
        fi
        http=$(option --dashboard-address :8788 "$@")
        note worker "http://127.0.0.1:$(port_of "$http")/health"
        has --dashboard-address "$@" || set -- --dashboard-address "$http" "$@"
        exec dask worker "$address" "$@"
        ;;
    *)
        exec "$role" "$@"
        ;;
esac
