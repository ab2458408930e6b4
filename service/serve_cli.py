"""`stylize serve`: run the HTTP service with uvicorn."""

from __future__ import annotations

import argparse
import os


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "serve",
        help="run the HTTP service (bundled models; embedded store unless STYLIZE_*_URL say)",
        description="Run the HTTP service. Settings come from STYLIZE_* environment variables "
        "(STYLIZE_DATA_DIR, STYLIZE_MODEL_DIR, STYLIZE_MAX_UPLOAD_BYTES, STYLIZE_API_KEY, "
        "STYLIZE_CORS_ORIGINS, STYLIZE_WORKERS, ...); options here override them. With "
        "STYLIZE_QUEUE_URL (redis://... or amqp://...) jobs go to `stylize worker` processes; "
        "STYLIZE_DATABASE_URL and STYLIZE_BLOB_URL share the data between machines.",
        epilog="""examples:
  stylize serve                                   # http://127.0.0.1:8000/
  stylize serve --host 0.0.0.0 --port 8080 --data-dir /srv/stylize
  STYLIZE_API_KEY=secret stylize serve --log-level warning""",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument(
        "--host",
        default="127.0.0.1",
        help="address to listen on (default 127.0.0.1; 0.0.0.0 for all)",
    )
    parser.add_argument("--port", type=int, default=8000, help="port (default 8000)")
    parser.add_argument(
        "--data-dir",
        default=None,
        help="where stored motions, style codes and results live "
        "(default $STYLIZE_DATA_DIR or ~/.local/share/stylize)",
    )
    parser.add_argument(
        "--log-level",
        default="info",
        choices=["critical", "error", "warning", "info", "debug"],
        help="the least severe log messages shown (default info)",
    )
    parser.set_defaults(func=serve)


def serve(args: argparse.Namespace) -> int:
    import uvicorn

    from service.app import create_app
    from service.server import protocol
    from service.settings import Settings
    from service.storage import StoreError, store_for

    os.umask(0o077)  # whatever the service writes is its user's only
    overrides = {"data_dir": args.data_dir} if args.data_dir else {}
    settings = Settings(**overrides)
    try:  # say so plainly if another server holds this data dir or a URL is wrong
        store_for(settings).close()  # (uvicorn would only log it); migrates the database
    except (StoreError, ValueError) as exc:
        print(f"stylize: error: {exc}", flush=True)
        return 2
    app = create_app(settings)
    print(
        f"stylize: serving on http://{args.host}:{args.port} (docs at /docs), "
        f"data in {settings.data_dir}",
        flush=True,
    )
    uvicorn.run(
        app,
        host=args.host,
        port=args.port,
        log_level=args.log_level,
        timeout_graceful_shutdown=10,
        http=protocol(settings.header_timeout_seconds, settings.max_connections),
        backlog=settings.listen_backlog,
    )
    return 0
