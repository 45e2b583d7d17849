"""``usv-colav-sim``: run a scenario on the SITL plant, speaking MAVLink like an ArduPilot Rover boat.

::

    usv-colav-sim --scenario config/scenarios/head_on.toml --speedup 20 \\
        --mavlink tcpin:127.0.0.1:5760 --mavlink udpout:127.0.0.1:14550 \\
        --ais-udp 127.0.0.1:10110 --log runs/head_on.jsonl --summary runs/head_on.json

Exits at the end of the scenario (``[scenario] duration_s`` or ``--duration``) after writing the
summary; SIGINT / SIGTERM stop it early (the summary is still written).  Exit status 0 on a completed
run, 2 on bad arguments or a bad scenario file, 1 on a runtime error.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import logging
import signal
import sys
from typing import Sequence

from sim.runner import DEFAULT_MAVLINK, PlantRunner, parse_hostport, parse_speedup

log = logging.getLogger("usv-colav-sim")


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="usv-colav-sim",
        description="SITL boat plant: runs a scenario and speaks MAVLink 2 like an ArduPilot Rover boat; "
                    "announces traffic as AIS_VESSEL and NMEA !AIVDM over UDP.")
    p.add_argument("--scenario", required=True, help="scenario TOML file (see config/scenarios/)")
    p.add_argument("--speedup", default="1",
                   help="simulated seconds per wall second (e.g. 1, 20, 100) or 'max' (default 1)")
    p.add_argument("--mavlink", action="append", metavar="URL",
                   help="MAVLink endpoint, repeatable: tcpin:HOST:PORT, tcp:HOST:PORT, udpin:HOST:PORT, "
                        "udpout:HOST:PORT, /dev/ttyX,BAUD (default tcpin:127.0.0.1:5760)")
    p.add_argument("--ais-udp", metavar="HOST:PORT", help="send NMEA 0183 !AIVDM datagrams here")
    p.add_argument("--ais-vessel-always", action="store_true",
                   help="send AIS_VESSEL on MAVLink for every AIS report without waiting for a "
                        "SET_MESSAGE_INTERVAL request (ArduPilot sends it only when asked)")
    p.add_argument("--log", metavar="FILE", help="ground-truth JSON-lines log")
    p.add_argument("--summary", metavar="FILE", help="end-of-run JSON summary")
    p.add_argument("--sysid", type=int, default=1, help="MAVLink system id (default 1)")
    p.add_argument("--compid", type=int, default=1, help="MAVLink component id (default 1)")
    p.add_argument("--step", type=float, default=None, help="integration step, s (default: scenario's)")
    p.add_argument("--duration", type=float, default=None, help="override the scenario duration, s")
    p.add_argument("--seed", type=int, default=0, help="seed for AIS noise / drops (default 0)")
    p.add_argument("--wait-for-client", type=float, default=0.0, metavar="SECONDS",
                   help="like ArduPilot SITL, hold the clock until a MAVLink peer connects (at most "
                        "SECONDS of wall time; default 0 = start at once)")
    p.add_argument("--signing-key", metavar="FILE",
                   help="MAVLink 2 signing as ArduPilot with this key installed (a passphrase file, key = "
                        "SHA-256 as MAVProxy's 'signing setup'); without it, SETUP_SIGNING installs one")
    p.add_argument("--signing-allow-unsigned", action="store_true",
                   help="with signing on, still accept unsigned input (ArduPilot does on its USB port)")
    p.add_argument("-v", "--verbose", action="count", default=0, help="debug logging")
    p.add_argument("-q", "--quiet", action="store_true", help="warnings and errors only")
    p.add_argument("--version", action="version", version=f"%(prog)s {_version()}")
    return p


def _version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("usv-colav")
    except PackageNotFoundError:   # pragma: no cover - running from a bare source tree
        return "unknown"



async def _amain(args: argparse.Namespace) -> int:
    runner = PlantRunner(
        args.scenario, speedup=args.speedup_value, mavlink=args.mavlink or list(DEFAULT_MAVLINK),
        ais_udp=args.ais_udp_value, log_path=args.log, summary_path=args.summary, system_id=args.sysid,
        component_id=args.compid, ais_vessel_always=args.ais_vessel_always, step_s=args.step,
        duration_s=args.duration, seed=args.seed, wait_for_client_s=args.wait_for_client or None,
        signing_key=args.signing_key_value, signing_allow_unsigned=args.signing_allow_unsigned)
    loop = asyncio.get_running_loop()
    for sig in (signal.SIGINT, signal.SIGTERM):
        try:
            loop.add_signal_handler(sig, runner.request_stop)
        except (NotImplementedError, RuntimeError):   # pragma: no cover - non-POSIX
            pass
    await runner.start()
    sc = runner.scenario.scenario
    log.info("usv-colav-sim %s: scenario %s (%s targets, %.0f s, step %.3f s), speed-up %s, sysid %d compid %d",
             _version(), sc.name, len(runner.scenario.targets), runner.duration_s, runner.step_s,
             args.speedup, args.sysid, args.compid)
    for i, ep in enumerate(runner.endpoints):
        log.info("MAVLink link %d: %s (port %d); a local peer connects with %s", i, ep.spec.url,
                 ep.local_port, runner.client_urls[i])
    log.info("MAVLink signing: %s", "off (SETUP_SIGNING turns it on)" if not runner.vehicle.signing.enabled
             else "on, unsigned input %s" % ("accepted" if args.signing_allow_unsigned else "dropped"))
    log.info("AIS NMEA over UDP to %s; AIS_VESSEL on MAVLink %s", "%s:%d" % args.ais_udp_value
             if args.ais_udp_value else "nowhere (no --ais-udp)",
             "always" if args.ais_vessel_always else "when asked (SET_MESSAGE_INTERVAL 301)")
    if args.log or args.summary:
        log.info("ground truth to %s, summary to %s", args.log or "-", args.summary or "stdout")
    try:
        summary = await runner.run()
    finally:
        await runner.stop()
    st = runner.stats
    log.info("plant stopped at t=%.1f s: %d steps, %d overruns, real-time factor %.1f, MAVLink in %d out %d",
             runner.t_s, st.steps, st.overruns, st.real_time_factor, runner.vehicle.stats.messages_in,
             runner.vehicle.stats.messages_out)
    if summary is not None and args.summary is None:
        print(json.dumps(summary, indent=2, default=str))
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    level = logging.WARNING if args.quiet else logging.DEBUG if args.verbose else logging.INFO
    logging.basicConfig(level=level, format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    try:
        args.speedup_value = parse_speedup(args.speedup)
        args.ais_udp_value = parse_hostport(args.ais_udp) if args.ais_udp else None
        from protocols.mavlink.signing import load_key_file

        args.signing_key_value = load_key_file(args.signing_key) if args.signing_key else None
        if not 1 <= args.sysid <= 255 or not 0 <= args.compid <= 255:
            raise ValueError("--sysid must be 1..255 and --compid 0..255")
        from protocols.mavlink.endpoints import parse_url

        for url in args.mavlink or []:
            parse_url(url)
        from sim.scenario import load_scenario

        args.scenario = load_scenario(args.scenario)
    except (ValueError, OSError) as exc:
        print(f"usv-colav-sim: error: {exc}", file=sys.stderr)
        return 2
    try:
        return asyncio.run(_amain(args))
    except KeyboardInterrupt:   # pragma: no cover
        return 130
    except OSError as exc:
        print(f"usv-colav-sim: error: {exc}", file=sys.stderr)
        return 1


if __name__ == "__main__":   # pragma: no cover
    sys.exit(main())
