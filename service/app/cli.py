"""Command line: ``python -m service capture request.json -o out.exr`` | ``display`` | ``serve``."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from service.app.capture import capture
from service.app.codecs import FORMATS, encode
from service.app.display import display
from service.app.settings import get_settings
from service.engine.errors import InputError

__all__ = ["main"]


def _run(kind: str, args) -> int:
    try:
        request = json.loads(Path(args.request).read_text())
    except (OSError, json.JSONDecodeError) as exc:
        print(f"error: cannot read {args.request}: {exc}", file=sys.stderr)
        return 2
    out = Path(args.output) if args.output else None
    fmt = args.format or (out.suffix.lstrip(".").lower() if out else "json")
    if fmt not in FORMATS:
        print(f"error: unsupported format {fmt!r} (json, exr, png)", file=sys.stderr)
        return 2
    try:
        result = (capture if kind == "capture" else display)(request, output_format=fmt)
        data = encode(result, fmt)
    except InputError as exc:
        print(f"error: {exc.field}: {exc.message}", file=sys.stderr)
        return 2
    if out:
        out.write_bytes(data)
        print(f"wrote {out} ({len(data)} bytes, {result.timing_s:.3f} s, estimated rmse {result.estimated_rmse})")
    else:
        sys.stdout.buffer.write(data)
    return 0


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m service", description="Sensorium simulation service")
    sub = parser.add_subparsers(dest="command", required=True)
    for name in ("capture", "display"):
        p = sub.add_parser(name, help=f"run a {name} request from a JSON file")
        p.add_argument("request", help="request JSON file")
        p.add_argument("-o", "--output", help="output file (.json, .exr or .png); stdout JSON if absent")
        p.add_argument("-f", "--format", choices=list(FORMATS), help="override the format")
    s = sub.add_parser("serve", help="run the HTTP service")
    s.add_argument("--host", default=None, help="default: SENSORIUM_HOST or 127.0.0.1")
    s.add_argument("--port", type=int, default=None, help="default: SENSORIUM_PORT or 8000")
    args = parser.parse_args(argv)
    if args.command == "serve":
        import uvicorn  # noqa: PLC0415  (the server, needed only to serve)

        settings = get_settings()
        # the HTTP layer sits above this one: uvicorn imports it by name
        # SIGTERM: uvicorn stops accepting, waits at most shutdown_timeout_s for requests, then the app's
        # lifespan stops the jobs (queued again for the next start) and the cluster
        uvicorn.run(
            "api.app:app",
            host=args.host or settings.host,
            port=args.port or settings.port,
            log_level="info",
            timeout_graceful_shutdown=max(1, int(settings.shutdown_timeout_s)),
            server_header=False,  # no "server: uvicorn" header
        )
        return 0
    return _run(args.command, args)
