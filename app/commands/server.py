"""Running the service: `serve` (embedded default), `api`, `worker`, `sweeper` (production processes),
and the API client commands `submit` and `status`.

`app/` never imports `worker/`: the worker and sweeper commands replace this process with
`python -m celery -A worker.celery_app ...` / `python -m worker.sweeper` (exec, so signals from a
process manager or `docker stop` reach Celery directly).
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path
from typing import Any

from app.core.datadir import DEFAULT_DATA_DIR
from app.core.errors import UserError


def _exec(argv: list[str]) -> int:
    """Replace this process with `argv` (never returns on success)."""
    sys.stdout.flush()
    sys.stderr.flush()
    try:
        os.execv(argv[0], argv)
    except OSError as exc:  # pragma: no cover - only when the interpreter vanished
        raise UserError(f"cannot start {' '.join(argv)}: {exc}") from exc
    return 1  # pragma: no cover


def celery_worker_argv(args: argparse.Namespace) -> list[str]:
    """The `celery worker` command line `drivebench worker` runs."""
    argv = [
        sys.executable,
        "-m",
        "celery",
        "-A",
        "worker.celery_app",
        "worker",
        "--loglevel",
        args.loglevel,
        "--concurrency",
        str(args.concurrency),
        # Gossip and mingle are cluster chatter the service does not use; they cost a broadcast round
        # per worker start. Event heartbeats stay on: Flower shows a worker online by them (health
        # counts workers from the heartbeat rows they write to the database).
        "--without-gossip",
        "--without-mingle",
    ]
    if args.hostname:
        argv += ["--hostname", args.hostname]
    if args.max_tasks_per_child:
        argv += ["--max-tasks-per-child", str(args.max_tasks_per_child)]
    return argv


def celery_beat_argv(args: argparse.Namespace) -> list[str]:
    schedule = args.schedule or os.path.join(os.environ.get("TMPDIR", "/tmp"), "drivebench-beat-schedule")
    return [
        sys.executable,
        "-m",
        "celery",
        "-A",
        "worker.celery_app",
        "beat",
        "--loglevel",
        args.loglevel,
        "--schedule",
        schedule,
    ]


def sweeper_loop_argv(args: argparse.Namespace) -> list[str]:
    argv = [sys.executable, "-m", "worker.sweeper", "--interval", f"{args.interval:g}"]
    if args.once:
        argv.append("--once")
    return argv


def run_serve(args: argparse.Namespace) -> int:
    from app.embedded import EmbeddedConfig, serve

    config = EmbeddedConfig(
        host=args.host, port=args.port, data_dir=Path(args.data_dir).resolve(), workers=args.workers
    )
    return serve(config)


def run_api(args: argparse.Namespace) -> int:
    import uvicorn

    from app.core.multiproc import ensure_metrics_dir

    ensure_metrics_dir("api")  # uvicorn's worker processes add up in one scrape

    uvicorn.run(
        "app.main:create_app",
        factory=True,
        host=args.host,
        port=args.port,
        workers=args.workers,
        proxy_headers=args.proxy_headers,
        forwarded_allow_ips=args.forwarded_allow_ips,
        log_level=args.loglevel.lower(),
    )
    return 0


def run_worker(args: argparse.Namespace) -> int:
    from app.core.multiproc import ensure_metrics_dir

    ensure_metrics_dir("worker")  # the pool processes add up in the metrics the worker serves
    return _exec(celery_worker_argv(args))


def run_sweeper(args: argparse.Namespace) -> int:
    from app.core.multiproc import ensure_metrics_dir

    ensure_metrics_dir("sweeper")
    if args.beat:
        return _exec(celery_beat_argv(args))
    return _exec(sweeper_loop_argv(args))


def run_submit(args: argparse.Namespace) -> int:
    from app.client import ClientConfig, DrivebenchClient, exit_code_for, format_status

    metadata = {
        key: str(value)
        for key, value in {
            "description": args.description,
            "setting": args.setting,
            "runtime_s": args.runtime_s,
            "hardware": args.hardware,
            "paper_url": args.paper_url,
            "code_url": args.code_url,
            "anonymous": "true" if args.anonymous else None,
        }.items()
        if value is not None
    }
    config = ClientConfig.resolve(args.server, args.token)
    with DrivebenchClient(config) as client:
        body = client.submit(
            Path(args.archive), track=args.track, method_name=args.method, fmt=args.format, metadata=metadata
        )
        print(f"submission {body['id']}: {body['status']}  {body.get('url', '')}".rstrip(), flush=True)
        if not args.wait:
            return 0
        final = client.wait(
            int(body["id"]),
            timeout_s=args.timeout,
            poll_s=args.poll,
            on_change=lambda status: print(f"  status: {status}", flush=True),
        )
    print(format_status(final))
    return exit_code_for(str(final.get("status")))


def run_status(args: argparse.Namespace) -> int:
    from app.client import ApiError, ClientConfig, DrivebenchClient, format_status

    config = ClientConfig.resolve(args.server, args.token)
    with DrivebenchClient(config) as client:
        try:
            body = client.status(args.id)
        except ApiError as exc:
            if exc.status_code == 404 and not config.token:
                # without a token only published submissions are visible: say what is missing
                raise UserError(
                    f"submission {args.id} is not public; seeing your own submissions needs an API "
                    "token: pass --token or set DRIVEBENCH_TOKEN (`drivebench token create NAME` prints one)"
                ) from None
            raise
    print(format_status(body))
    return 0


def _run_transition(args: argparse.Namespace, action: str) -> int:
    from app.client import ClientConfig, DrivebenchClient, require_token

    config = ClientConfig.resolve(args.server, args.token)
    require_token(config, f"`drivebench {action}`")
    with DrivebenchClient(config) as client:
        body = getattr(client, action)(args.id)
    published = "published" if body.get("published") else "not published"
    print(
        f"submission {body.get('id')}: {body.get('status')}, {published}"
        f"  (track {body.get('track')}, method {body.get('method_name')})"
    )
    return 0


def run_publish(args: argparse.Namespace) -> int:
    return _run_transition(args, "publish")


def run_unpublish(args: argparse.Namespace) -> int:
    return _run_transition(args, "unpublish")


def run_withdraw(args: argparse.Namespace) -> int:
    return _run_transition(args, "withdraw")


def run_submissions(args: argparse.Namespace) -> int:
    from app.client import ClientConfig, DrivebenchClient, format_submissions, require_token

    config = ClientConfig.resolve(args.server, args.token)
    require_token(config, "`drivebench submissions`")
    with DrivebenchClient(config) as client:
        rows = client.my_submissions(args.track)
        tracks = [args.track] if args.track else [t["name"] for t in client.benchmark().get("tracks", [])]
        quotas = {track: client.quota(track) for track in tracks}
    print(format_submissions(rows, quotas))
    return 0


#: `drivebench methods edit` options and the API fields they set.
METHOD_FIELDS = (
    "description",
    "setting",
    "runtime_s",
    "hardware",
    "paper_url",
    "code_url",
    "monocular",
    "bibtex",
)


def _read_bibtex(path: str) -> str:
    """The text of `--bibtex FILE` (the server checks it is one entry; an empty file removes it)."""
    from pathlib import Path

    try:
        return Path(path).read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise UserError(f"{path}: cannot read the BibTeX file ({exc})") from exc


def run_methods(args: argparse.Namespace) -> int:
    from app.client import ClientConfig, DrivebenchClient, format_methods, require_token

    config = ClientConfig.resolve(args.server, args.token)
    require_token(config, "`drivebench methods`")
    with DrivebenchClient(config) as client:
        if getattr(args, "methods_command", None) != "edit":
            print(format_methods(client.methods()))
            return 0
        changes = {key: getattr(args, key) for key in METHOD_FIELDS if getattr(args, key) is not None}
        if "bibtex" in changes:
            changes["bibtex"] = _read_bibtex(changes["bibtex"])
        if not changes:
            raise UserError(f"methods edit: nothing to change (give one of {', '.join(_method_flags())})")
        body = client.update_method(args.id, changes)
    print(f"method {body.get('id')} ({body.get('name')}) updated: {', '.join(sorted(changes))}")
    print(format_methods([body]))
    return 0


def _method_flags() -> list[str]:
    return ["--" + key.replace("_", "-") for key in METHOD_FIELDS]


def _client_options(parser: argparse.ArgumentParser, *, nested: bool = False) -> None:
    """--server and --token; `nested` for a sub-command of a parser that has them too (argparse
    would otherwise reset the parent's values to the sub-command's defaults)."""
    default: Any = argparse.SUPPRESS if nested else None
    parser.add_argument(
        "--server", default=default, help="server URL (default $DRIVEBENCH_SERVER or http://127.0.0.1:8000)"
    )
    parser.add_argument("--token", default=default, help="API token (default $DRIVEBENCH_TOKEN)")


def register(subparsers: Any) -> None:
    serve = subparsers.add_parser(
        "serve",
        help="run the whole service on this machine (SQLite, embedded broker, supervised workers)",
        description="Embedded default: everything under --data-dir; first start generates and loads the "
        "demo benchmark, scores the baselines and prints admin credentials once. Ctrl-C stops it.",
    )
    serve.add_argument("--host", default="127.0.0.1", help="interface to listen on (default 127.0.0.1)")
    serve.add_argument("--port", type=int, default=8000, help="HTTP port (default 8000)")
    serve.add_argument(
        "--data-dir",
        default=str(DEFAULT_DATA_DIR),
        help=f"database, broker and logs (default ./{DEFAULT_DATA_DIR})",
    )
    serve.add_argument("--workers", type=int, default=1, help="scoring worker processes (default 1)")
    serve.set_defaults(handler=run_serve)

    api = subparsers.add_parser("api", help="production: the HTTP API (uvicorn), configured by environment")
    api.add_argument("--host", default="0.0.0.0", help="interface (default 0.0.0.0)")
    api.add_argument("--port", type=int, default=8000, help="HTTP port (default 8000)")
    api.add_argument("--workers", type=int, default=1, help="uvicorn worker processes (default 1)")
    api.add_argument(
        "--proxy-headers", action="store_true", help="trust X-Forwarded-* from --forwarded-allow-ips"
    )
    api.add_argument("--forwarded-allow-ips", default="127.0.0.1", help="proxies trusted for X-Forwarded-*")
    api.add_argument("--loglevel", default="info", help="log level (default info)")
    api.set_defaults(handler=run_api)

    worker = subparsers.add_parser(
        "worker", help="production: a Celery scoring worker (python -m celery -A worker.celery_app worker)"
    )
    worker.add_argument("--concurrency", type=int, default=1, help="pool processes (default 1)")
    worker.add_argument("--hostname", help="Celery node name (default celery@HOST)")
    worker.add_argument("--loglevel", default="INFO", help="log level (default INFO)")
    worker.add_argument(
        "--max-tasks-per-child",
        type=int,
        default=0,
        help="recycle a pool process after N tasks",
    )
    worker.set_defaults(handler=run_worker)

    sweeper = subparsers.add_parser(
        "sweeper",
        help="production: re-send lost queued work, re-queue expired leases",
    )
    sweeper.add_argument("--interval", type=float, default=30.0, help="seconds between passes (default 30)")
    sweeper.add_argument("--once", action="store_true", help="run one pass and exit")
    sweeper.add_argument(
        "--beat",
        action="store_true",
        help="run Celery beat (schedules submissions.sweep on workers)",
    )
    sweeper.add_argument("--schedule", help="Celery beat schedule file (with --beat)")
    sweeper.add_argument("--loglevel", default="INFO", help="log level for --beat (default INFO)")
    sweeper.set_defaults(handler=run_sweeper)

    submit = subparsers.add_parser("submit", help="upload a submission to a drivebench server")
    submit.add_argument("archive", help="zip of <session>.txt files, or one trajectory file")
    submit.add_argument("--track", required=True, help="track name")
    submit.add_argument("--method", required=True, help="method name")
    submit.add_argument(
        "--format", default="tum", choices=["tum", "kitti", "euroc", "drive"], help="trajectory format"
    )
    _client_options(submit)
    submit.add_argument("--wait", action="store_true", help="poll until scored and print the results")
    submit.add_argument("--timeout", type=float, default=600.0, help="seconds --wait waits (default 600)")
    submit.add_argument("--poll", type=float, default=1.0, help="seconds between polls (default 1)")
    submit.add_argument("--description")
    submit.add_argument("--setting", help="sensors used, e.g. mono+IMU")
    submit.add_argument("--runtime-s", dest="runtime_s", type=float)
    submit.add_argument("--hardware")
    submit.add_argument("--paper-url", dest="paper_url")
    submit.add_argument("--code-url", dest="code_url")
    submit.add_argument("--anonymous", action="store_true")
    submit.set_defaults(handler=run_submit)

    status = subparsers.add_parser("status", help="status and results of a submission")
    status.add_argument("id", type=int, help="submission id")
    _client_options(status)
    status.set_defaults(handler=run_status)

    for name, handler, what in (
        ("publish", run_publish, "put a scored submission on the public leaderboard"),
        ("unpublish", run_unpublish, "take a submission off the public leaderboard"),
        ("withdraw", run_withdraw, "withdraw a submission for good (never ranked or re-scored again)"),
    ):
        parser = subparsers.add_parser(name, help=what)
        parser.add_argument("id", type=int, help="submission id")
        _client_options(parser)
        parser.set_defaults(handler=handler)

    mine = subparsers.add_parser(
        "submissions", help="my submissions with their status, and my remaining quota per track"
    )
    mine.add_argument("--track", help="only this track")
    _client_options(mine)
    mine.set_defaults(handler=run_submissions)

    methods = subparsers.add_parser("methods", help="my methods: list (default) or edit their metadata")
    _client_options(methods)
    methods.set_defaults(handler=run_methods)
    methods_sub = methods.add_subparsers(dest="methods_command", metavar="SUBCOMMAND")
    listing = methods_sub.add_parser("list", help="list my methods (the default)")
    _client_options(listing, nested=True)
    listing.set_defaults(handler=run_methods)
    edit = methods_sub.add_parser("edit", help="change a method's metadata (shown on the leaderboard)")
    edit.add_argument("id", type=int, help="method id (see `drivebench methods`)")
    edit.add_argument("--description")
    edit.add_argument("--setting", help="sensors used, e.g. mono+IMU")
    edit.add_argument("--runtime-s", dest="runtime_s", type=float)
    edit.add_argument("--hardware")
    edit.add_argument("--paper-url", dest="paper_url")
    edit.add_argument("--code-url", dest="code_url")
    edit.add_argument("--monocular", action=argparse.BooleanOptionalAction, default=None)
    edit.add_argument(
        "--bibtex",
        metavar="FILE",
        help="a file with one BibTeX entry citing the method (empty file: remove it)",
    )
    _client_options(edit, nested=True)
    edit.set_defaults(handler=run_methods)
