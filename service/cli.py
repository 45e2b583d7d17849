"""``usv-colav``: the operator's command line.

::

    usv-colav run [--config FILE] [--records DIR] [--log-level LEVEL] [--log-format kv|json]
    usv-colav check-config [FILE]       # prints the effective config (TOML), or the error; exit 2
    usv-colav report RUN_DIR [--out DIR] [--wait]
    usv-colav campaign run|report|replay ...   # scenario campaigns (campaign/, an entry-point plugin)
    usv-colav replay NMEA_LOG [--speed X] ...  # a recorded AIS log paced into the service against the plant

``--config`` defaults to ``$USV_COLAV_CONFIG``, else the embedded defaults; ``USV_COLAV__SECTION__KEY``
environment variables override any key.  ``run`` stops on SIGINT/SIGTERM, handing control back to
the autopilot mode it took it from, within ``guidance.shutdown_timeout_s``.

Exit status: 0 ok, 1 runtime error, 2 bad configuration or arguments.
"""

from __future__ import annotations

import argparse
import asyncio
import datetime as _dt
import json
import logging
import os
import sys
from typing import NoReturn, Sequence

_RESERVED = set(logging.LogRecord("", 0, "", 0, "", (), None).__dict__) | {"message", "asctime"}


class KeyValueFormatter(logging.Formatter):
    """``ts=... level=INFO logger=usv_colav.app event=started vessel=usv1 ...`` (messages are key=value)."""

    def format(self, record: logging.LogRecord) -> str:
        ts = _dt.datetime.fromtimestamp(record.created, _dt.timezone.utc).isoformat(timespec="milliseconds")
        msg = record.getMessage()
        if "=" not in msg.split(" ", 1)[0]:
            msg = f"msg={json.dumps(msg)}"
        out = f"ts={ts} level={record.levelname} logger={record.name} {msg}"
        if record.exc_info:
            out += " exc=" + json.dumps(self.formatException(record.exc_info))
        return out


class JsonFormatter(logging.Formatter):
    """One JSON object per line: ts, level, logger, msg (+ the key=value pairs of msg as fields)."""

    def format(self, record: logging.LogRecord) -> str:
        ts = _dt.datetime.fromtimestamp(record.created, _dt.timezone.utc).isoformat(timespec="milliseconds")
        msg = record.getMessage()
        obj = {"ts": ts, "level": record.levelname, "logger": record.name, "msg": msg}
        for tok in msg.split(" "):
            k, sep, v = tok.partition("=")
            if sep and k.isidentifier() and k not in obj:
                obj[k] = v
        if record.exc_info:
            obj["exc"] = self.formatException(record.exc_info)
        return json.dumps(obj, separators=(",", ":"))


def setup_logging(level: str = "INFO", fmt: str = "kv", stream=None) -> None:
    handler = logging.StreamHandler(stream or sys.stderr)
    handler.setFormatter(JsonFormatter() if fmt == "json" else KeyValueFormatter())
    root = logging.getLogger()
    for h in list(root.handlers):
        root.removeHandler(h)
    root.addHandler(handler)
    root.setLevel(level)
    logging.getLogger("zenoh").setLevel(logging.WARNING)


def _version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("usv-colav")
    except PackageNotFoundError:   # pragma: no cover - running from a bare source tree
        return "unknown"


def build_parser() -> argparse.ArgumentParser:
    plugins = _plugin_names()
    p = argparse.ArgumentParser(prog="usv-colav", description="Collision-avoidance service for unmanned "
                                "surface vessels, beside an ArduPilot Rover autopilot.",
                                epilog=("installed plugin commands (each has its own --help): " + ", ".join(plugins))
                                if plugins else None)
    p.add_argument("--version", action="version", version=f"%(prog)s {_version()}")
    sub = p.add_subparsers(dest="command", required=True)
    r = sub.add_parser("run", help="run the avoidance daemon")
    r.add_argument("--config", "-c", help="TOML config file (default $USV_COLAV_CONFIG, else built-in defaults)")
    r.add_argument("--records", help="run directory for the decision log (overrides records.dir)")
    r.add_argument("--log-level", choices=["DEBUG", "INFO", "WARNING", "ERROR"])
    r.add_argument("--log-format", choices=["kv", "json"])
    c = sub.add_parser("check-config", help="print the effective configuration, or the error (exit 2)")
    c.add_argument("config", nargs="?", help="TOML config file")
    sub.add_parser("warm-up", help="compile the decision kernels into numba's on-disk cache (once per "
                   "machine and CPU model; 'make venv' and the Docker build run it)")
    rep = sub.add_parser("report", help="summary table and plots of a run directory")
    rep.add_argument("run_dir")
    rep.add_argument("--out", help="where to write report.md and the plots (default RUN_DIR)")
    rep.add_argument("--wait", action="store_true", help="import the plotting stack first, then wait for a "
                     "line (or end of file) on stdin before reading RUN_DIR: for a caller that starts the "
                     "report while the run is still going (make demo)")
    return p


def _cmd_run(args) -> int:
    from service.config import ConfigError, load_config   # here: 'report' needs none of it (~1 s)

    overrides = {}
    try:
        cfg = load_config(args.config)
        if args.records or args.log_level or args.log_format:
            rec = cfg.records.model_dump()
            if args.records:
                rec["dir"] = args.records
            if args.log_level:
                rec["log_level"] = args.log_level
            if args.log_format:
                rec["log_format"] = args.log_format
            overrides["records"] = rec
            cfg = load_config(args.config, **overrides)
    except ConfigError as exc:
        print(f"usv-colav: {exc}", file=sys.stderr)
        return 2
    setup_logging(cfg.records.log_level, cfg.records.log_format)
    from service.app import run_service

    try:
        return asyncio.run(run_service(cfg))
    except KeyboardInterrupt:  # a second Ctrl-C during shutdown
        return 1


def _cmd_check(args) -> int:
    from service.config import ConfigError, dump_toml, load_config

    try:
        cfg = load_config(args.config)
    except ConfigError as exc:
        print(f"usv-colav: {exc}", file=sys.stderr)
        return 2
    src = args.config or "built-in defaults"
    sys.stdout.write(f"# effective configuration ({src} + USV_COLAV__* environment)\n")
    sys.stdout.write(dump_toml(cfg))
    return 0


def _cmd_warm_up() -> int:
    import time

    t0 = time.perf_counter()
    sys.stdout.write("usv-colav: compiling decision kernels once (cached afterwards; ~8 s on 2 idle cores, "
                     "up to ~40 s on busy ones, when cold; ~1 s when cached) ...\n")
    sys.stdout.flush()
    from service.decision import warmup
    from service.decision._kernels import HAVE_NUMBA

    s = warmup()
    where = "numba on-disk cache" if HAVE_NUMBA else "no numba: numpy path, nothing to compile"
    sys.stdout.write(f"usv-colav: decision kernels ready in {time.perf_counter() - t0:.1f} s "
                     f"(warm-up {s:.1f} s, {where})\n")
    return 0


def _preload_until_told(preload) -> None:
    """``report --wait``: ``preload()`` on this thread at the lowest priority (it uses only idle CPU while
    the run goes on), until stdin gives a line or ends; then back to the normal priority at once, even
    mid-import.  Without a way back (not root, RLIMIT_NICE) the priority is left alone."""
    import os
    import threading

    main_tid = threading.get_native_id()
    old = None
    try:
        import resource

        old = os.getpriority(os.PRIO_PROCESS, main_tid)
        soft = resource.getrlimit(resource.RLIMIT_NICE)[0]     # the floor is 20 - soft
        may_restore = os.geteuid() == 0 or soft == resource.RLIM_INFINITY or 20 - soft <= old
        if sys.platform.startswith("linux") and may_restore:
            os.setpriority(os.PRIO_PROCESS, main_tid, 19)      # Linux: this thread only
        else:
            old = None
    except (ImportError, AttributeError, OSError):
        old = None

    def wait_and_restore() -> None:
        sys.stdin.readline()
        if old is not None:
            try:
                os.setpriority(os.PRIO_PROCESS, main_tid, old)
            except OSError:
                pass

    waiter = threading.Thread(target=wait_and_restore, name="report-wait", daemon=True)
    waiter.start()
    try:
        preload()
    finally:
        waiter.join()


def _cmd_report(args) -> int:
    if args.wait:
        def preload() -> None:
            from service.report import preload_plotting

            preload_plotting()

        _preload_until_told(preload)
    from service.report import ReportError, make_report

    def table_first(table: str) -> None:     # the summary at once; the plots follow (drawn in parallel)
        sys.stdout.write(table)
        sys.stdout.flush()

    try:
        _, _, files = make_report(args.run_dir, args.out, parallel=True, on_table=table_first)
    except ReportError as exc:
        print(f"usv-colav report: {exc}", file=sys.stderr)
        return 2
    sys.stdout.write("\nwritten:\n" + "".join(f"  {f}\n" for f in files))
    return 0


def _plugins():
    """The subcommands other installed packages add through the ``usv_colav.commands`` entry point
    (the campaign: it sits above the service and the plant, so the service never imports it)."""
    from importlib.metadata import entry_points

    return entry_points(group="usv_colav.commands")


def _plugin_names() -> list[str]:
    """The plugin subcommands' names, for ``--help`` (listing them imports nothing)."""
    return sorted({ep.name for ep in _plugins()})


def _plugin(name: str):
    """The plugin subcommand ``name``, loaded; None when none is installed."""
    for ep in _plugins():
        if ep.name == name:
            return ep.load()
    return None


def _leave_process(code: int) -> NoReturn:
    """End the ``run`` process once the service has stopped, without the interpreter's finalization.

    By then every session is closed, the records are written and the hand-back is done or logged;
    what finalization would add is a hazard.  CPython before 3.14 terminates (``pthread_exit``) any
    thread that takes the GIL once finalization has begun (CPython gh-87135); a thread inside native
    frames that catch unwinding (Rust / PyO3 before PyO3 #6085, C++) then aborts the process with
    ``FATAL: exception not rethrown`` (exit 134) after a clean ``event=stopped``.  Zenoh's runtime
    keeps ~10 native threads beside the interpreter that are not ours to join, and a non-daemon
    callback thread that never returns would keep the process alive past its bounded shutdown.  So:
    flush the logs and the standard streams, then ``os._exit`` with the service's exit status."""
    logging.shutdown()
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except Exception:   # a closed or broken pipe: nothing left to say
            pass
    os._exit(code)


def main(argv: Sequence[str] | None = None) -> int:
    """The command line.  ``argv`` None (the console script, ``python -m service``): this is the
    process, and ``run`` leaves it through :func:`_leave_process` once the service has stopped;
    with an explicit ``argv`` (tests, embedding) ``run`` returns its exit status like the others."""
    process = argv is None
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv and not argv[0].startswith("-") and argv[0] not in ("run", "check-config", "report"):
        plugin = _plugin(argv[0])
        if plugin is not None:
            return plugin(argv[1:])
    args = build_parser().parse_args(argv)
    if args.command == "run":
        code = _cmd_run(args)
        if process:
            _leave_process(code)
        return code
    if args.command == "check-config":
        return _cmd_check(args)
    if args.command == "report":
        return _cmd_report(args)
    if args.command == "warm-up":
        return _cmd_warm_up()
    return 2  # pragma: no cover


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
