"""Pieces of the plant runner that need no event loop: run statistics, argument parsing, peer URLs,
NMEA lines of an AIS report, datagram chunking, JSON output and the ground-truth records adapter.
(:mod:`sim.runner` re-exports what other code imports from it.)"""

from __future__ import annotations

import asyncio
import logging
import math
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Iterable, Sequence

if TYPE_CHECKING:
    from protocols.mavlink.endpoints import Endpoint

log = logging.getLogger("sim.runner")


@dataclass
class RunnerStats:
    steps: int = 0
    overruns: int = 0              # the loop fell behind the requested speed-up and re-anchored
    ais_reports: int = 0
    ais_datagrams: int = 0
    ais_send_errors: int = 0
    wall_s: float = 0.0            # wall time spent in run()
    sim_s: float = 0.0             # simulated time advanced in run()

    @property
    def real_time_factor(self) -> float:
        return self.sim_s / self.wall_s if self.wall_s > 0 else math.nan


def parse_speedup(value: str | float | None) -> float | None:
    """``"max"`` / None / inf -> None (as fast as possible); else a positive float."""
    if value is None:
        return None
    if isinstance(value, str):
        if value.strip().lower() in ("max", "inf", "fast"):
            return None
        value = float(value)
    value = float(value)
    if math.isinf(value):
        return None
    if not value > 0:
        raise ValueError(f"speedup must be > 0 or 'max', got {value!r}")
    return value


def parse_hostport(value: str | tuple[str, int]) -> tuple[str, int]:
    """``"HOST:PORT"`` -> (host, port)."""
    if isinstance(value, tuple):
        return str(value[0]), int(value[1])
    host, sep, port_s = str(value).rpartition(":")
    if not sep or not host:
        raise ValueError(f"expected HOST:PORT, got {value!r}")
    port = int(port_s)
    if not 0 < port < 65536:
        raise ValueError(f"port out of range in {value!r}")
    return host.strip("[]"), port


def _client_url(ep: Endpoint) -> str:
    """How a peer on this machine reaches the endpoint (pymavlink-style string)."""
    spec = ep.spec
    host = spec.host if spec.host not in ("", "0.0.0.0", "::") else "127.0.0.1"
    if spec.kind == "tcpin":
        return f"tcp:{host}:{ep.local_port}"
    if spec.kind == "udpin":
        return f"udpout:{host}:{ep.local_port}"
    if spec.kind == "udpout":
        return f"udpin:{spec.host}:{spec.port}"
    if spec.kind == "tcp":
        return f"tcpin:{spec.host}:{spec.port}"
    return spec.url


def _nmea_lines_of(rep: Any) -> list[str]:
    """The !AIVDM sentences carried by an AIS report (``.sentences`` / ``.nmea`` / ``.lines``)."""
    for key in ("sentences", "nmea", "lines"):
        val = rep.get(key) if isinstance(rep, dict) else getattr(rep, key, None)
        if isinstance(val, str):
            return [val]
        if isinstance(val, (list, tuple)):
            return [str(x) for x in val]
    if isinstance(rep, str):
        return [rep]
    return []


class _AisUdpProtocol(asyncio.DatagramProtocol):
    def __init__(self, owner: Any) -> None:
        self.owner = owner

    def error_received(self, exc: Exception) -> None:   # nobody listening yet: ICMP unreachable
        self.owner.stats.ais_send_errors += 1


def _chunks(parts: Sequence[bytes], limit: int) -> Iterable[bytes]:
    buf: list[bytes] = []
    size = 0
    for p in parts:
        if buf and size + len(p) > limit:
            yield b"".join(buf)
            buf, size = [], 0
        buf.append(p)
        size += len(p)
    if buf:
        yield b"".join(buf)


def nmea_datagrams(reports: Iterable[Any], limit: int) -> Iterable[bytes]:
    """The ``!AIVDM`` sentences of AIS reports as UDP payloads: CRLF-terminated lines, at most
    ``limit`` bytes per datagram (a line is never split)."""
    lines = [(ln.rstrip("\r\n") + "\r\n").encode("ascii", "replace") for rep in reports for ln in _nmea_lines_of(rep)]
    return _chunks(lines, limit)


def _write_json(path: Path, obj: Any) -> None:
    import json

    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(obj, indent=2, default=_json_default) + "\n")


def _json_default(o: Any) -> Any:
    try:
        import numpy as np

        if isinstance(o, np.generic):
            return o.item()
        if isinstance(o, np.ndarray):
            return o.tolist()
    except Exception:
        pass
    if hasattr(o, "_asdict"):
        return o._asdict()
    if hasattr(o, "__dataclass_fields__"):
        import dataclasses

        return dataclasses.asdict(o)
    return str(o)


# --------------------------------------------------------------------------- records adapter
class _Recorder:
    """Owns the log file and a :class:`sim.records.GroundTruthRecorder` (updated every step, so the
    minimum separations are exact at the step resolution; lines at the scenario's record rate)."""

    def __init__(self, scenario: Any, plant: Any, log_path: Path | None) -> None:
        from sim.records import GroundTruthRecorder

        self._file = None
        if log_path is not None:
            log_path.parent.mkdir(parents=True, exist_ok=True)
            self._file = open(log_path, "w", encoding="utf-8")
        self._rec = GroundTruthRecorder(plant, self._file)
        self._rec.update()            # the initial state (t = 0)

    def step(self, plant: Any) -> None:
        self._rec.update()

    def close(self, plant: Any) -> dict | None:
        try:
            self._rec.update()        # the final state, whatever the sampling phase
            return self._rec.summary()
        finally:
            if self._file is not None:
                self._file.close()
                self._file = None


def _open_recorder(scenario: Any, plant: Any, log_path: Path | None) -> Any:
    return _Recorder(scenario, plant, log_path)


def _summary_of(scenario: Any, plant: Any) -> dict:
    """Minimal summary when the records could not be closed: final time and own-ship position."""
    own = plant.own
    return {"scenario": getattr(getattr(scenario, "scenario", None), "name", "?"),
            "t_end_s": float(plant.t_s),
            "own_final": {"north_m": float(own.north_m), "east_m": float(own.east_m)}}
