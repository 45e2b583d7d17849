"""Sans-I/O MAVLink vehicle for the SITL plant: it looks like an ArduPilot Rover boat on the wire.

Bytes (or parsed messages) go in, MAVLink 2 frames come out; everything is driven by the plant's
simulated time (``plant.t_s``), so the same rules hold in real time and sped up.  No sockets,
clocks or tasks here: :mod:`sim.runner` owns those.

Public API::

    v = MavlinkVehicle(plant, system_id=1, component_id=1, ais_vessel_always=False)
    v.receive(data: bytes, peer: str)      # raw bytes from one peer (one MavCodec per peer)
    v.handle_message(msg)                  # an already parsed pymavlink message
    v.update()                             # once per plant step: telemetry, timeouts, autopilot events
    v.push_ais(reports)                    # AIS reports that became due (for AIS_VESSEL, id 301)
    v.drain() -> bytes                     # every frame queued since the last drain, concatenated
    v.drain_frames() -> list[bytes]        # the same, one item per frame (for datagram links)
    v.stats                                # counters (VehicleStats), incl. per-peer codec stats
    v.intervals_s                          # {msgid: interval_s} of the streamed messages (0 = off)

What it imitates (ArduPilot Rover 4.5, ``Rover/GCS_Mavlink.cpp``, ``libraries/GCS_MAVLink``):

* HEARTBEAT 1 Hz: MAV_TYPE_SURFACE_BOAT, MAV_AUTOPILOT_ARDUPILOTMEGA, base_mode =
  CUSTOM_MODE_ENABLED | MANUAL_INPUT_ENABLED (MANUAL) | GUIDED_ENABLED (AUTO, GUIDED, RTL, LOITER) |
  SAFETY_ARMED (armed); Rover never sets AUTO_ENABLED.  custom_mode = Rover mode number; system_status
  STANDBY in HOLD, ACTIVE otherwise.
* Streams grouped like the SRx_ parameters (EXT_STAT, POSITION, EXTRA1..3, ADSB) with per-message
  intervals (MAV_CMD_SET_MESSAGE_INTERVAL: -1 off, 0 default, else us) and REQUEST_DATA_STREAM.
  AIS_VESSEL (301) belongs to the ADSB group, which is off by default (SR_ADSB = 0).  Intervals are
  vehicle-wide (one schedule for every link), a simplification of ArduPilot's per-channel rates.
* Commands: COMMAND_LONG and COMMAND_INT both get a COMMAND_ACK (UNSUPPORTED when unknown).
* GUIDED: SET_POSITION_TARGET_GLOBAL_INT / _LOCAL_NED / SET_ATTITUDE_TARGET decoded exactly as
  ``GCS_MAVLINK_Rover::handle_set_position_target_*`` does (Rover's type-mask bits: POS 0-1, VEL 3-4,
  ACC 6-7, YAW 10, YAW_RATE 11); ignored outside GUIDED.  The 3 s target timeout lives in the
  autopilot (``sim.autopilot``), which emits the STATUSTEXT we forward.
* Mission microservice (MISSION type only) with sim-time retries (1 s) and an 8 s upload timeout,
  as ``MissionItemProtocol``.  Seq 0 is HOME.
* PARAM protocol for WP_SPEED and the other autopilot parameters (MAV_PARAM_TYPE_REAL32).
* Messages addressed to another target_system (or a target_component other than 0 / ours) are ignored.
* Garbage, CRC errors, unknown ids (counted by the codec) and out-of-range fields (NaN, bad
  enums, bad lat/lon; counted in ``stats.rejected``) are dropped; a handler exception is counted,
  never raised.
"""

from __future__ import annotations

import inspect
import logging
import math
import time
from dataclasses import dataclass, field
from typing import Any, Callable, Iterable

from protocols.geo import deg_to_e7, e7_to_deg
from protocols.mavlink import mav
from protocols.mavlink.codec import MavCodec
from sim.autopilot import MODE_NAMES, MODE_NUMBERS
from sim.dynamics import wrap_pi

log = logging.getLogger(__name__)

# ---------------------------------------------------------------------------------------------------
# constants

AUTOPILOT_MODES = {"AUTO", "GUIDED", "RTL", "LOITER"}      # Mode::is_autopilot_mode() in Rover
MANUAL_INPUT_MODES = {"MANUAL"}                            # Mode::has_manual_input()

FORCE_ARM_MAGIC = 21196

# Rover's type-mask bits (Rover/defines.h: only x/y are looked at, z is a boat's don't-care)
POS_IGNORE = (1 << 0) | (1 << 1)
VEL_IGNORE = (1 << 3) | (1 << 4)
ACC_IGNORE = (1 << 6) | (1 << 7)
YAW_IGNORE = 1 << 10
YAW_RATE_IGNORE = 1 << 11
ATT_YAW_RATE_IGNORE = 1 << 2
ATT_THROTTLE_IGNORE = 1 << 6

GLOBAL_FRAMES = {
    mav.MAV_FRAME_GLOBAL, mav.MAV_FRAME_GLOBAL_INT, mav.MAV_FRAME_GLOBAL_RELATIVE_ALT,
    mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, mav.MAV_FRAME_GLOBAL_TERRAIN_ALT,
    mav.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT,
}
LOCAL_FRAMES = {mav.MAV_FRAME_LOCAL_NED, mav.MAV_FRAME_LOCAL_OFFSET_NED, mav.MAV_FRAME_BODY_NED,
                mav.MAV_FRAME_BODY_OFFSET_NED}

# message ids we can produce
M = mav
ID_HEARTBEAT = M.MAVLINK_MSG_ID_HEARTBEAT
ID_SYS_STATUS = M.MAVLINK_MSG_ID_SYS_STATUS
ID_SYSTEM_TIME = M.MAVLINK_MSG_ID_SYSTEM_TIME
ID_GPS_RAW_INT = M.MAVLINK_MSG_ID_GPS_RAW_INT
ID_ATTITUDE = M.MAVLINK_MSG_ID_ATTITUDE
ID_LOCAL_POSITION_NED = M.MAVLINK_MSG_ID_LOCAL_POSITION_NED
ID_GLOBAL_POSITION_INT = M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT
ID_MISSION_CURRENT = M.MAVLINK_MSG_ID_MISSION_CURRENT
ID_NAV_CONTROLLER_OUTPUT = M.MAVLINK_MSG_ID_NAV_CONTROLLER_OUTPUT
ID_VFR_HUD = M.MAVLINK_MSG_ID_VFR_HUD
ID_POSITION_TARGET_GLOBAL_INT = M.MAVLINK_MSG_ID_POSITION_TARGET_GLOBAL_INT
ID_AUTOPILOT_VERSION = M.MAVLINK_MSG_ID_AUTOPILOT_VERSION
ID_HOME_POSITION = M.MAVLINK_MSG_ID_HOME_POSITION
ID_AIS_VESSEL = M.MAVLINK_MSG_ID_AIS_VESSEL
ID_EXTENDED_SYS_STATE = M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE

# SRx_ stream groups (Rover/GCS_Mavlink.cpp), restricted to what this plant produces.
STREAM_GROUPS: dict[str, tuple[int, ...]] = {
    "EXT_STAT": (ID_SYS_STATUS, ID_MISSION_CURRENT, ID_GPS_RAW_INT, ID_NAV_CONTROLLER_OUTPUT,
                 ID_POSITION_TARGET_GLOBAL_INT),
    "POSITION": (ID_GLOBAL_POSITION_INT, ID_LOCAL_POSITION_NED),
    "EXTRA1": (ID_ATTITUDE,),
    "EXTRA2": (ID_VFR_HUD,),
    "EXTRA3": (ID_SYSTEM_TIME,),
    "ADSB": (ID_AIS_VESSEL,),
}
# MAV_DATA_STREAM ids -> group (REQUEST_DATA_STREAM); ADSB has no MAV_DATA_STREAM id.
DATA_STREAM_GROUPS = {
    M.MAV_DATA_STREAM_EXTENDED_STATUS: "EXT_STAT",
    M.MAV_DATA_STREAM_POSITION: "POSITION",
    M.MAV_DATA_STREAM_EXTRA1: "EXTRA1",
    M.MAV_DATA_STREAM_EXTRA2: "EXTRA2",
    M.MAV_DATA_STREAM_EXTRA3: "EXTRA3",
}
# Default rates (Hz) as a Rover SITL with a GCS attached typically streams them.
DEFAULT_GROUP_RATES_HZ = {"EXT_STAT": 2.0, "POSITION": 5.0, "EXTRA1": 10.0, "EXTRA2": 4.0,
                          "EXTRA3": 1.0, "ADSB": 0.0}
HEARTBEAT_INTERVAL_S = 1.0

# messages a client may ask for with MAV_CMD_REQUEST_MESSAGE / SET_MESSAGE_INTERVAL
PRODUCIBLE = {ID_HEARTBEAT, ID_SYS_STATUS, ID_SYSTEM_TIME, ID_GPS_RAW_INT, ID_ATTITUDE,
              ID_LOCAL_POSITION_NED, ID_GLOBAL_POSITION_INT, ID_MISSION_CURRENT,
              ID_NAV_CONTROLLER_OUTPUT, ID_VFR_HUD, ID_POSITION_TARGET_GLOBAL_INT,
              ID_AUTOPILOT_VERSION, ID_HOME_POSITION, ID_AIS_VESSEL, ID_EXTENDED_SYS_STATE}

# mission protocol timing (ArduPilot MissionItemProtocol), on simulated time
MISSION_REQUEST_RETRY_S = 1.0
MISSION_UPLOAD_TIMEOUT_S = 8.0

# ArduPilot's AP_AIS re-sends an unchanged vessel after this long
AIS_RESEND_S = 30.0

FLIGHT_SW_VERSION = (4 << 24) | (5 << 16) | (7 << 8) | mav.FIRMWARE_VERSION_TYPE_OFFICIAL
CAPABILITIES = (mav.MAV_PROTOCOL_CAPABILITY_MISSION_FLOAT | mav.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
                | mav.MAV_PROTOCOL_CAPABILITY_MISSION_INT | mav.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
                | mav.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
                | mav.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_GLOBAL_INT
                | mav.MAV_PROTOCOL_CAPABILITY_SET_ATTITUDE_TARGET
                | mav.MAV_PROTOCOL_CAPABILITY_MAVLINK2
                | mav.MAV_PROTOCOL_CAPABILITY_COMPASS_CALIBRATION)

_SENSORS = (mav.MAV_SYS_STATUS_SENSOR_3D_GYRO | mav.MAV_SYS_STATUS_SENSOR_3D_ACCEL
            | mav.MAV_SYS_STATUS_SENSOR_3D_MAG | mav.MAV_SYS_STATUS_SENSOR_GPS
            | mav.MAV_SYS_STATUS_AHRS | mav.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
            | mav.MAV_SYS_STATUS_SENSOR_BATTERY)

_KNOWN_MAV_CMDS = frozenset(mav.enums["MAV_CMD"].keys())


def _finite(*xs: float) -> bool:
    return all(isinstance(x, (int, float)) and math.isfinite(x) for x in xs)


def _wrap_2pi(a: float) -> float:
    return a % (2.0 * math.pi)


def _cdeg_0_36000(rad: float) -> int:
    """Compass angle (rad) -> centidegrees in [0, 35999]."""
    c = int(round(math.degrees(_wrap_2pi(rad)) * 100.0))
    return 0 if c >= 36000 else c


def _valid_latlon_e7(lat_e7: int, lon_e7: int) -> bool:
    """ArduPilot ``check_latlng``: |lat| <= 90 deg, |lon| <= 180 deg."""
    return abs(lat_e7) <= 900000000 and abs(lon_e7) <= 1800000000


def quaternion_yaw_rad(q: Iterable[float]) -> float:
    """Yaw (rad, NED, clockwise from north) of a [w, x, y, z] quaternion (ZYX Euler, as
    ArduPilot's ``Quaternion::get_euler_yaw``)."""
    w, x, y, z = (float(c) for c in q)
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


# ---------------------------------------------------------------------------------------------------
# state records


@dataclass
class VehicleStats:
    """What came in and what we did with it."""

    messages_in: int = 0
    messages_out: int = 0
    commands: int = 0
    other_target: int = 0          # addressed to another system / component: ignored
    handler_errors: int = 0        # a bug in a handler: message dropped, vehicle keeps running
    unhandled: dict[str, int] = field(default_factory=dict)   # valid messages we do not act on
    rejected: dict[str, int] = field(default_factory=dict)    # bad fields, wrong mode, bad mask...

    def reject(self, reason: str) -> None:
        self.rejected[reason] = self.rejected.get(reason, 0) + 1


@dataclass
class _Upload:
    count: int
    src: tuple[int, int]
    items: list = field(default_factory=list)
    last_rx_s: float = 0.0
    last_req_s: float = 0.0
    legacy: bool = False

    @property
    def next_seq(self) -> int:
        return len(self.items)


@dataclass
class _AisEntry:
    fields: dict
    updated_s: float
    sent_s: float = -math.inf


# ---------------------------------------------------------------------------------------------------


class MavlinkVehicle:
    """ArduPilot-Rover-like MAVLink face of a :class:`sim.plant.Plant` (sans-I/O)."""

    def __init__(self, plant: Any, *, system_id: int = 1, component_id: int = 1,
                 ais_vessel_always: bool = False, unix_epoch_s: float | None = None,
                 banner: bool = True) -> None:
        self.plant = plant
        self.system_id = int(system_id)
        self.component_id = int(component_id)
        self.ais_vessel_always = bool(ais_vessel_always)
        self._tx = MavCodec(self.system_id, self.component_id)
        self._rx: dict[str, MavCodec] = {}
        self._out: list[bytes] = []
        self.stats = VehicleStats()
        self.unix_epoch_s = time.time() if unix_epoch_s is None else float(unix_epoch_s)
        # streaming
        self.intervals_s: dict[int, float] = {}
        self._default_intervals_s: dict[int, float] = {}
        for group, ids in STREAM_GROUPS.items():
            rate = DEFAULT_GROUP_RATES_HZ[group]
            for mid in ids:
                self._default_intervals_s[mid] = 1.0 / rate if rate > 0 else 0.0
        self.intervals_s.update(self._default_intervals_s)
        self.intervals_s[ID_HEARTBEAT] = HEARTBEAT_INTERVAL_S
        self._default_intervals_s[ID_HEARTBEAT] = HEARTBEAT_INTERVAL_S
        self._default_intervals_s.setdefault(ID_HOME_POSITION, 0.0)
        self._default_intervals_s.setdefault(ID_EXTENDED_SYS_STATE, 0.0)
        self._next_due: dict[int, float] = {}
        self._earliest_due = -math.inf
        self._fields_cache: dict[str, float] | None = None
        # mission transfers
        self._upload: _Upload | None = None
        # AIS_VESSEL table (AP_AIS-like): mmsi -> entry, plus a round-robin cursor
        self._ais: dict[int, _AisEntry] = {}
        self._ais_cursor = 0
        # params
        self._extra_params: dict[str, float] = {
            "SYSID_THISMAV": float(self.system_id),
            "SYSID_MYGCS": 255.0,
        }
        self._sim_params: dict[str, tuple[Callable[[], float], Callable[[float], Any] | None]] = {}
        self._register_plant_params()
        # home = own ship's start position until the autopilot has one (it sets it at arming)
        own = self._own()
        self._home_ned = (float(own.north_m), float(own.east_m))
        if banner:
            self.send_statustext(mav.MAV_SEVERITY_INFO, "ArduRover V4.5.7 (usv-colav SITL plant)")
            self.send_statustext(mav.MAV_SEVERITY_INFO, "Frame: BOAT")

    def _register_plant_params(self) -> None:
        """SIM_* parameters of the plant: AIS noise / drop probability (writable), step (read-only)."""
        ais = getattr(self.plant, "ais", None)
        if ais is not None and hasattr(ais, "noise_m"):
            def set_noise(v: float) -> bool:
                if not v >= 0.0:
                    return False
                ais.noise_m = float(v)
                return True

            def set_drop(v: float) -> bool:
                if not 0.0 <= v <= 1.0:
                    return False
                ais.drop_prob = float(v)
                return True

            self.register_param("SIM_AIS_NOISE", lambda: ais.noise_m, set_noise)
            self.register_param("SIM_AIS_DROP", lambda: ais.drop_prob, set_drop)
        if hasattr(self.plant, "step_s"):
            self.register_param("SIM_STEP_S", lambda: self.plant.step_s)

    # ------------------------------------------------------------------------------------- plumbing
    @property
    def ap(self) -> Any:
        return self.plant.autopilot

    @property
    def now_s(self) -> float:
        return float(self.plant.t_s)

    @property
    def time_boot_ms(self) -> int:
        return int(round(self.now_s * 1000.0)) & 0xFFFFFFFF

    def _own(self) -> Any:
        return self.plant.own

    def _latlon(self, north_m: float, east_m: float) -> tuple[float, float]:
        return self.plant.frame.to_geodetic(north_m, east_m)

    def _to_ned(self, lat_deg: float, lon_deg: float) -> tuple[float, float]:
        return self.plant.frame.to_ned(lat_deg, lon_deg)

    def send(self, msg: Any) -> None:
        """Queue one message (encoded now, so sequence numbers follow queue order)."""
        try:
            self._out.append(self._tx.encode(msg))
            self.stats.messages_out += 1
        except Exception:  # a bad value in our own message must not stop the plant
            self.stats.handler_errors += 1
            log.exception("cannot encode %s", getattr(msg, "get_type", lambda: "?")())

    def drain(self) -> bytes:
        """All frames queued since the last call, concatenated (every endpoint gets the same)."""
        if not self._out:
            return b""
        data = b"".join(self._out)
        self._out.clear()
        return data

    def drain_frames(self) -> list[bytes]:
        """All frames queued since the last call, one ``bytes`` per MAVLink frame."""
        out, self._out = self._out, []
        return out

    @property
    def codec_stats(self) -> dict[str, Any]:
        """Per-peer codec counters (garbage, CRC errors, unknown ids) summed over peers."""
        tot = {"bytes_in": 0, "messages_in": 0, "bad_data": 0, "crc_errors": 0, "unknown_ids": 0,
               "parser_resets": 0}
        for c in self._rx.values():
            for k in tot:
                tot[k] += getattr(c.stats, k)
        tot["peers"] = len(self._rx)
        return tot

    def receive(self, data: bytes, peer: str = "") -> None:
        """Bytes from one peer (one parser per peer key).  Never raises."""
        codec = self._rx.get(peer)
        if codec is None:
            if len(self._rx) > 256:   # bound per-peer state against address churn
                self._rx.pop(next(iter(self._rx)))
            codec = self._rx[peer] = MavCodec(self.system_id, self.component_id)
        for msg in codec.feed(data):
            self.handle_message(msg)

    # ------------------------------------------------------------------------------------- dispatch
    def _addressed_to_us(self, msg: Any) -> bool:
        ts = getattr(msg, "target_system", None)
        if ts is not None and ts not in (0, self.system_id):
            return False
        tc = getattr(msg, "target_component", None)
        if tc is not None and ts not in (None, 0) and tc not in (0, self.component_id):
            return False
        return True

    def handle_message(self, msg: Any) -> None:
        """Act on one parsed message.  Never raises."""
        self.stats.messages_in += 1
        try:
            if msg.get_srcSystem() == self.system_id and msg.get_srcComponent() == self.component_id:
                self.stats.reject("own_echo")     # our own frame looped back
                return
            if not self._addressed_to_us(msg):
                self.stats.other_target += 1
                return
            handler = self._HANDLERS.get(msg.get_type())
            if handler is None:
                name = msg.get_type()
                self.stats.unhandled[name] = self.stats.unhandled.get(name, 0) + 1
                return
            handler(self, msg)
        except Exception:
            self.stats.handler_errors += 1
            log.exception("handler failed for %r", msg)

    # -------------------------------------------------------------------------------------- update
    def update(self) -> None:
        """Call after every plant step: autopilot events, mission timeouts, streamed telemetry."""
        now = self.now_s
        self._fields_cache = None
        self._forward_autopilot_events()
        if self._upload is not None:
            self._mission_timeouts(now)
        if now + 1e-9 < self._earliest_due:
            return
        earliest = math.inf
        next_due = self._next_due
        for mid, interval in self.intervals_s.items():
            if interval <= 0.0:
                continue
            due = next_due.get(mid)
            if due is None:
                due = now   # first emission now
            if now + 1e-9 >= due:
                self._emit(mid)
                due += interval
                if due <= now:           # fell behind (e.g. big step): re-anchor
                    due = now + interval
                next_due[mid] = due
            elif mid not in next_due:
                next_due[mid] = due
            if due < earliest:
                earliest = due
        self._earliest_due = earliest
        self._fields_cache = None

    def _emit(self, mid: int) -> None:
        if mid == ID_AIS_VESSEL:
            self._send_next_ais()
            return
        msg = self._build(mid)
        if msg is not None:
            self.send(msg)

    def _forward_autopilot_events(self) -> None:
        drain = getattr(self.ap, "drain_events", None)
        if drain is None:
            return
        for ev in drain():
            kind = type(ev).__name__
            if kind == "ItemReached":
                self.send(self._tx.mav.mission_item_reached_encode(int(ev.seq)))
            elif kind == "MissionCurrent":
                self.send(self._build(ID_MISSION_CURRENT))
            elif kind == "StatusText":
                self.send_statustext(int(getattr(ev, "severity", mav.MAV_SEVERITY_INFO)), str(ev.text))
            elif kind == "ModeChanged":
                self.send(self._build(ID_HEARTBEAT))

    def send_statustext(self, severity: int, text: str) -> None:
        """STATUSTEXT; texts longer than 50 chars are split into chunks (MAVLink 2 id/chunk_seq)."""
        raw = text.encode("ascii", "replace")
        if len(raw) <= 50:
            self.send(self._tx.mav.statustext_encode(severity, raw))
            return
        self._st_id = (getattr(self, "_st_id", 0) % 65535) + 1
        for i in range(0, len(raw), 50):
            self.send(self._tx.mav.statustext_encode(severity, raw[i:i + 50], self._st_id, i // 50))

    # --------------------------------------------------------------------------------- telemetry
    def _own_fields(self) -> dict[str, float]:
        """Own-ship values for telemetry (cached for the duration of one update)."""
        if self._fields_cache is not None:
            return self._fields_cache
        o = self._own()
        north, east = float(o.north_m), float(o.east_m)
        heading = float(o.heading_rad)
        sog = float(getattr(o, "sog_mps", math.hypot(getattr(o, "u", 0.0), getattr(o, "v", 0.0))))
        cog = float(getattr(o, "cog_rad", heading))
        r = float(getattr(o, "r", 0.0))
        lat = getattr(o, "lat_deg", None)
        lon = getattr(o, "lon_deg", None)
        if lat is None or lon is None:
            lat, lon = self._latlon(north, east)
        f = {"north": north, "east": east, "heading": heading, "sog": sog, "cog": cog, "r": r,
             "vn": sog * math.cos(cog), "ve": sog * math.sin(cog), "lat": float(lat), "lon": float(lon)}
        self._fields_cache = f
        return f

    def _throttle_pct(self) -> int:
        """Surge force as a percentage of the hull's maximum (negative astern)."""
        signed = getattr(self.plant, "throttle_signed_pct", None)
        if signed is not None and _finite(signed):
            return int(round(float(signed)))
        tau = getattr(self._own(), "tau_u_n", None)
        vessel = getattr(self.plant, "vessel", None)
        tmax = getattr(vessel, "tau_u_max_n", None)
        if tau is None or not tmax or not _finite(tau, tmax):
            return 0
        return int(round(100.0 * float(tau) / float(tmax)))

    def _heartbeat(self) -> Any:
        mode = str(self.ap.mode)
        base = mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        if mode in MANUAL_INPUT_MODES:
            base |= mav.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED
        if mode in AUTOPILOT_MODES:
            base |= mav.MAV_MODE_FLAG_GUIDED_ENABLED
        if bool(self.ap.armed):
            base |= mav.MAV_MODE_FLAG_SAFETY_ARMED
        status = mav.MAV_STATE_STANDBY if mode == "HOLD" else mav.MAV_STATE_ACTIVE
        return self._tx.mav.heartbeat_encode(mav.MAV_TYPE_SURFACE_BOAT, mav.MAV_AUTOPILOT_ARDUPILOTMEGA,
                                             base, int(self.ap.custom_mode), status, 3)

    def _mission_len(self) -> int:
        try:
            return len(self.ap.mission)
        except Exception:
            return 0

    def _mission_current(self) -> Any:
        n = self._mission_len()
        seq = int(getattr(self.ap, "current_seq", 0))
        mode = str(self.ap.mode)
        if n <= 1:
            state = mav.MISSION_STATE_NO_MISSION
        elif getattr(self.ap, "mission_complete", False):
            state = mav.MISSION_STATE_COMPLETE
        elif mode == "AUTO":
            state = mav.MISSION_STATE_ACTIVE
        elif seq > 1:
            state = mav.MISSION_STATE_PAUSED
        else:
            state = mav.MISSION_STATE_NOT_STARTED
        return self._tx.mav.mission_current_encode(seq, max(n - 1, 0), state, 1 if mode == "AUTO" else 0)

    def _nav_output(self) -> Any | None:
        if str(self.ap.mode) not in AUTOPILOT_MODES:
            return None      # Rover sends it only in autopilot modes
        nav = getattr(self.ap, "nav_output", None)
        if nav is None:
            return None

        def g(*names, default=0.0):
            for n in names:
                if isinstance(nav, dict) and n in nav:
                    return nav[n]
                if hasattr(nav, n):
                    return getattr(nav, n)
            return default

        nav_bearing = g("nav_bearing_rad", "desired_course_rad", "nav_bearing", default=0.0)
        target_bearing = g("target_bearing_rad", "target_bearing", default=0.0)
        wp_dist = g("wp_dist_m", "wp_distance_m", "wp_dist", default=0.0)
        xtrack = g("xtrack_error_m", "xtrack_m", "xtrack_error", default=0.0)
        speed_err = g("speed_error_mps", "aspd_error", default=0.0)
        vals = [float(x) if x is not None and _finite(float(x)) else 0.0
                for x in (nav_bearing, target_bearing, wp_dist, xtrack, speed_err)]
        nb, tb, wd, xt, se = vals
        return self._tx.mav.nav_controller_output_encode(
            0.0, 0.0, int(round(math.degrees(wrap_pi(nb)))), int(round(math.degrees(wrap_pi(tb)))),
            int(min(max(wd, 0.0), 65535)), 0.0, se, xt)

    def _position_target(self) -> Any | None:
        """POSITION_TARGET_GLOBAL_INT: what GUIDED (or AUTO/RTL) is driving to / at."""
        mode = str(self.ap.mode)
        if mode not in AUTOPILOT_MODES:
            return None
        pt = getattr(self.ap, "position_target", None)
        if pt is None and mode in ("AUTO", "RTL"):
            # Rover reports the destination (get_desired_location) in AUTO/RTL
            if mode == "RTL":
                pt = {"north_m": self.home_ned[0], "east_m": self.home_ned[1]}
            else:
                seq = int(getattr(self.ap, "current_seq", 0))
                items = self.ap.mission
                if 0 < seq < len(items):
                    pt = {"north_m": items[seq].north_m, "east_m": items[seq].east_m}
        if pt is None:
            return None

        def g(name, default=None):
            if isinstance(pt, dict):
                return pt.get(name, default)
            return getattr(pt, name, default)

        f = self._own_fields()
        north, east = g("north_m"), g("east_m")
        course, speed = g("course_rad"), g("speed_mps")
        yaw_rate = g("yaw_rate_rps")
        mask = 0xF000 | (1 << 2) | (1 << 5) | (1 << 6) | (1 << 7) | (1 << 8)
        if north is not None and east is not None and _finite(north, east):
            lat, lon = self._latlon(float(north), float(east))
        else:
            lat, lon = self._latlon(f["north"], f["east"])
            mask |= POS_IGNORE
        vx = vy = yaw = yr = 0.0
        if course is not None and speed is not None and _finite(course, speed):
            vx, vy = float(speed) * math.cos(course), float(speed) * math.sin(course)
            yaw = wrap_pi(float(course))
        else:
            mask |= VEL_IGNORE | YAW_IGNORE
        if yaw_rate is not None and _finite(yaw_rate):
            yr = float(yaw_rate)
        else:
            mask |= YAW_RATE_IGNORE
        return self._tx.mav.position_target_global_int_encode(
            self.time_boot_ms, mav.MAV_FRAME_GLOBAL_INT, mask, deg_to_e7(lat), deg_to_e7(lon), 0.0,
            vx, vy, 0.0, 0.0, 0.0, 0.0, yaw, yr)

    @property
    def home_ned(self) -> tuple[float, float]:
        """HOME (north_m, east_m): the autopilot's home (RTL target), else the start position."""
        h = getattr(self.ap, "home", None)
        if h is not None:
            return (float(h[0]), float(h[1]))
        return self._home_ned

    @home_ned.setter
    def home_ned(self, value: tuple[float, float]) -> None:
        self._home_ned = (float(value[0]), float(value[1]))
        setter = getattr(self.ap, "set_home", None)
        if setter is not None:
            setter(*self._home_ned)

    def _home_position(self) -> Any:
        lat, lon = self._latlon(*self.home_ned)
        return self._tx.mav.home_position_encode(
            deg_to_e7(lat), deg_to_e7(lon), 0, self.home_ned[0], self.home_ned[1], 0.0,
            [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0, int(round(self.now_s * 1e6)))

    def _autopilot_version(self) -> Any:
        return self._tx.mav.autopilot_version_encode(
            CAPABILITIES, FLIGHT_SW_VERSION, 0, 0, 0, [0] * 8, [0] * 8, [0] * 8, 0x1209, 0x5741,
            0x5553564341560000 | self.system_id)

    def _build(self, mid: int) -> Any | None:
        """Build one telemetry message by id, or None if it does not apply right now."""
        tx = self._tx.mav
        if mid == ID_HEARTBEAT:
            return self._heartbeat()
        if mid == ID_MISSION_CURRENT:
            return self._mission_current()
        if mid == ID_NAV_CONTROLLER_OUTPUT:
            return self._nav_output()
        if mid == ID_POSITION_TARGET_GLOBAL_INT:
            return self._position_target()
        if mid == ID_HOME_POSITION:
            return self._home_position()
        if mid == ID_AUTOPILOT_VERSION:
            return self._autopilot_version()
        if mid == ID_EXTENDED_SYS_STATE:   # ArduPilot's generic one: Rover has no VTOL / landed state
            return tx.extended_sys_state_encode(mav.MAV_VTOL_STATE_UNDEFINED, mav.MAV_LANDED_STATE_UNDEFINED)
        if mid == ID_SYS_STATUS:
            return tx.sys_status_encode(_SENSORS, _SENSORS, _SENSORS, 100, 12600, -1, -1, 0, 0, 0, 0, 0, 0)
        if mid == ID_SYSTEM_TIME:
            return tx.system_time_encode(int(round((self.unix_epoch_s + self.now_s) * 1e6)), self.time_boot_ms)
        f = self._own_fields()
        lat, lon = f["lat"], f["lon"]
        if mid == ID_GLOBAL_POSITION_INT:
            return tx.global_position_int_encode(
                self.time_boot_ms, deg_to_e7(lat), deg_to_e7(lon), 0, 0,
                int(round(f["vn"] * 100.0)), int(round(f["ve"] * 100.0)), 0, _cdeg_0_36000(f["heading"]))
        if mid == ID_LOCAL_POSITION_NED:
            return tx.local_position_ned_encode(self.time_boot_ms, f["north"], f["east"], 0.0,
                                                f["vn"], f["ve"], 0.0)
        if mid == ID_ATTITUDE:
            return tx.attitude_encode(self.time_boot_ms, 0.0, 0.0, wrap_pi(f["heading"]), 0.0, 0.0, f["r"])
        if mid == ID_VFR_HUD:
            thr = self._throttle_pct()
            hdg = int(round(math.degrees(_wrap_2pi(f["heading"])))) % 360
            # VFR_HUD.throttle is uint16 (0..100): astern thrust is reported by its magnitude
            return tx.vfr_hud_encode(f["sog"], f["sog"], hdg, min(abs(thr), 100), 0.0, 0.0)
        if mid == ID_GPS_RAW_INT:
            cog = _cdeg_0_36000(f["cog"]) if f["sog"] > 0.05 else 0
            return tx.gps_raw_int_encode(int(round(self.now_s * 1e6)), mav.GPS_FIX_TYPE_RTK_FIXED, deg_to_e7(lat),
                                         deg_to_e7(lon), 0, 70, 120, int(round(f["sog"] * 100.0)), cog, 16)
        return None

    # ------------------------------------------------------------------------------------- AIS
    def push_ais(self, reports: Iterable[Any]) -> None:
        """AIS reports that became due at the current sim time (from ``plant.ais_due``).

        Each report must provide the AIS_VESSEL field dict (``report.mavlink`` / ``.ais_vessel`` /
        ``.mavlink_fields``, or a dict with those keys, or the field dict itself).  Like ArduPilot's
        AP_AIS the latest report per MMSI is kept and sent one vessel per AIS_VESSEL interval tick,
        only if it changed (or 30 s passed); with ``ais_vessel_always`` each report goes out at once.
        """
        now = self.now_s
        for rep in reports:
            fields = _ais_fields_of(rep)
            if fields is None:
                continue
            mmsi = int(fields.get("MMSI", 0))
            self._ais[mmsi] = _AisEntry(fields=fields, updated_s=now,
                                        sent_s=self._ais.get(mmsi, _AisEntry({}, now)).sent_s)
            if self.ais_vessel_always:
                self._send_ais(self._ais[mmsi], now)

    def _send_ais(self, entry: _AisEntry, now: float) -> None:
        f = entry.fields
        tslc = int(min(max(now - entry.updated_s, 0.0), 255.0))
        msg = self._tx.mav.ais_vessel_encode(
            int(f.get("MMSI", 0)), int(f.get("lat", 0)), int(f.get("lon", 0)), int(f.get("COG", 36000)),
            int(f.get("heading", 36000)), int(f.get("velocity", 0)), int(f.get("turn_rate", 0)),
            int(f.get("navigational_status", 0)), int(f.get("type", 0)), int(f.get("dimension_bow", 0)),
            int(f.get("dimension_stern", 0)), int(f.get("dimension_port", 0)),
            int(f.get("dimension_starboard", 0)), _b(f.get("callsign", b""), 7), _b(f.get("name", b""), 20),
            tslc, int(f.get("flags", 0)))
        self.send(msg)
        entry.sent_s = now

    def _send_next_ais(self) -> None:
        if not self._ais:
            return
        now = self.now_s
        keys = list(self._ais)
        n = len(keys)
        for i in range(n):
            self._ais_cursor = (self._ais_cursor + 1) % n
            e = self._ais[keys[self._ais_cursor]]
            if e.sent_s < e.updated_s or now - e.sent_s > AIS_RESEND_S:
                self._send_ais(e, now)
                return

    # ------------------------------------------------------------------------------------- params
    def _param_table(self) -> dict[str, float]:
        """Name -> value: the autopilot's numeric parameters, then our own (SYSID_*)."""
        table: dict[str, float] = {}
        params = getattr(self.ap, "params", None)
        if isinstance(params, dict):
            for k, v in params.items():
                if isinstance(v, (int, float)) and not isinstance(v, bool) and len(k) <= 16:
                    table[str(k)] = float(v)
        extra = getattr(self.plant, "params", None)
        if isinstance(extra, dict):
            for k, v in extra.items():
                if isinstance(v, (int, float)) and not isinstance(v, bool) and len(k) <= 16:
                    table.setdefault(str(k), float(v))
        for k, v in self._extra_params.items():
            table.setdefault(k, v)
        for k, (getter, _setter) in self._sim_params.items():
            try:
                v = float(getter())
            except Exception:
                continue
            table.setdefault(k, v)
        return table

    def register_param(self, name: str, getter: Callable[[], float],
                       setter: Callable[[float], Any] | None = None) -> None:
        """Expose a plant-side parameter (like ArduPilot SITL's ``SIM_*``) over the PARAM protocol;
        without a setter it is read-only (PARAM_SET is answered with the unchanged value)."""
        if len(name) > 16:
            raise ValueError("MAVLink parameter names are at most 16 characters")
        self._sim_params[name] = (getter, setter)

    def _set_param(self, name: str, value: float) -> bool:
        setter = getattr(self.ap, "set_param", None)
        params = getattr(self.ap, "params", None)
        if isinstance(params, dict) and name in params:
            if setter is not None:
                res = setter(name, value)
                return res is not False
            params[name] = value
            return True
        plant_params = getattr(self.plant, "params", None)
        if isinstance(plant_params, dict) and name in plant_params:
            plant_setter = getattr(self.plant, "set_param", None)
            if plant_setter is not None:
                return plant_setter(name, value) is not False
            plant_params[name] = value
            return True
        if name in self._sim_params:
            _getter, setter_fn = self._sim_params[name]
            if setter_fn is None:
                return False
            try:
                return setter_fn(value) is not False
            except (ValueError, TypeError):
                return False
        if name in self._extra_params:
            if name == "SYSID_THISMAV":
                return False   # needs a reboot in ArduPilot; read-only here
            self._extra_params[name] = value
            return True
        return False

    def _param_value(self, name: str, table: dict[str, float]) -> Any:
        names = list(table)
        return self._tx.mav.param_value_encode(name.encode("ascii"), table[name], mav.MAV_PARAM_TYPE_REAL32,
                                               len(names), names.index(name))

    def _on_param_request_list(self, msg: Any) -> None:
        table = self._param_table()
        for name in table:
            self.send(self._param_value(name, table))

    def _on_param_request_read(self, msg: Any) -> None:
        table = self._param_table()
        names = list(table)
        if msg.param_index >= 0:
            if msg.param_index >= len(names):
                self.stats.reject("param_index")
                return
            name = names[msg.param_index]
        else:
            name = _param_name(msg.param_id)
            if name not in table:
                self.stats.reject("param_unknown")
                return
        self.send(self._param_value(name, table))

    def _on_param_set(self, msg: Any) -> None:
        name = _param_name(msg.param_id)
        value = float(msg.param_value)
        if not _finite(value):
            self.stats.reject("param_nan")
            return
        table = self._param_table()
        if name not in table:
            self.stats.reject("param_unknown")
            return
        if not self._set_param(name, value):
            self.stats.reject("param_readonly")
        table = self._param_table()
        self.send(self._param_value(name, table))

    # ---------------------------------------------------------------------------------- commands
    def _ack(self, msg: Any, command: int, result: int) -> None:
        self.send(self._tx.mav.command_ack_encode(command, result, 0, 0, msg.get_srcSystem(),
                                                  msg.get_srcComponent()))

    def _on_command_long(self, msg: Any) -> None:
        p = [msg.param1, msg.param2, msg.param3, msg.param4, msg.param5, msg.param6, msg.param7]
        self._command(msg, int(msg.command), p, lat_lon=(msg.param5, msg.param6), frame=None)

    def _on_command_int(self, msg: Any) -> None:
        p = [msg.param1, msg.param2, msg.param3, msg.param4, float(msg.x), float(msg.y), msg.z]
        self._command(msg, int(msg.command), p, lat_lon=(e7_to_deg(msg.x), e7_to_deg(msg.y)), frame=int(msg.frame),
                      latlon_e7=(int(msg.x), int(msg.y)))

    def _command(self, msg: Any, cmd: int, p: list[float], *, lat_lon, frame, latlon_e7=None) -> None:
        self.stats.commands += 1
        handler = self._COMMANDS.get(cmd)
        if handler is None:
            self._ack(msg, cmd, mav.MAV_RESULT_UNSUPPORTED)
            return
        result, after = handler(self, msg, p, lat_lon, latlon_e7)
        self._ack(msg, cmd, result)
        for m in after:          # messages that follow the ACK (ArduPilot queues them after it)
            if m is not None:
                self.send(m)

    def _cmd_arm(self, msg, p, *_):
        if not _finite(p[0], p[1]):
            self.stats.reject("nan_param")
            return mav.MAV_RESULT_DENIED, []
        force = abs(p[1] - FORCE_ARM_MAGIC) < 0.5
        if p[0] == 1.0:
            if bool(self.ap.armed):
                return mav.MAV_RESULT_ACCEPTED, []
            ok, reason = self._call_arm(True, force)
            if not ok:
                self.send_statustext(mav.MAV_SEVERITY_CRITICAL, f"Arm: {reason}" if reason else "Arm: failed")
                return mav.MAV_RESULT_FAILED, []
            return mav.MAV_RESULT_ACCEPTED, [self._heartbeat()]
        if p[0] == 0.0:
            if not bool(self.ap.armed):
                return mav.MAV_RESULT_ACCEPTED, []
            ok, reason = self._call_arm(False, force)
            if not ok:
                self.send_statustext(mav.MAV_SEVERITY_CRITICAL, f"Disarm: {reason}" if reason else "Disarm: failed")
                return mav.MAV_RESULT_FAILED, []
            return mav.MAV_RESULT_ACCEPTED, [self._heartbeat()]
        return mav.MAV_RESULT_UNSUPPORTED, []

    def _call_arm(self, armed: bool, force: bool) -> tuple[bool, str]:
        """The autopilot's arm(); ``force`` (21196) is passed on if the autopilot takes it (it skips
        the pre-arm checks in ArduPilot)."""
        try:
            takes_force = "force" in inspect.signature(self.ap.arm).parameters
        except (TypeError, ValueError):
            takes_force = False
        res = self.ap.arm(armed, force=force) if takes_force else self.ap.arm(armed)
        if isinstance(res, tuple):
            return bool(res[0]), str(res[1]) if len(res) > 1 else ""
        return bool(res) if res is not None else True, ""

    def _set_mode_common(self, base_mode: float, custom_mode: float) -> int:
        """ArduPilot ``GCS_MAVLINK::_set_mode_common``."""
        if not _finite(base_mode, custom_mode):
            self.stats.reject("nan_param")
            return mav.MAV_RESULT_DENIED
        if int(base_mode) & mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            number = int(custom_mode)
            if number not in MODE_NAMES:
                self.stats.reject("bad_mode")
                return mav.MAV_RESULT_FAILED
            ok, _reason = _ok_reason(self.ap.set_mode(number))
            return mav.MAV_RESULT_ACCEPTED if ok else mav.MAV_RESULT_FAILED
        return mav.MAV_RESULT_DENIED

    def _cmd_do_set_mode(self, msg, p, *_):
        res = self._set_mode_common(p[0], p[1])
        return res, ([self._heartbeat()] if res == mav.MAV_RESULT_ACCEPTED else [])

    def _on_set_mode(self, msg: Any) -> None:
        res = self._set_mode_common(float(msg.base_mode), float(msg.custom_mode))
        # ArduPilot acks SET_MODE with a COMMAND_ACK whose "command" is the message id (11)
        self._ack(msg, mav.MAVLINK_MSG_ID_SET_MODE, res)
        if res == mav.MAV_RESULT_ACCEPTED:
            self.send(self._heartbeat())

    @staticmethod
    def _mode_command(mode: str):
        """Handler of a command that just switches mode (NAV_RETURN_TO_LAUNCH, MISSION_START)."""
        def handler(self, msg, p, *_):
            ok, _r = _ok_reason(self.ap.set_mode(mode))
            return (mav.MAV_RESULT_ACCEPTED if ok else mav.MAV_RESULT_FAILED), []
        return handler

    def _cmd_request_message(self, msg, p, *_):
        if not _finite(p[0]):
            self.stats.reject("nan_param")
            return mav.MAV_RESULT_DENIED, []
        mid = int(p[0])
        if mid not in PRODUCIBLE:
            return mav.MAV_RESULT_FAILED, []
        if mid == ID_AIS_VESSEL:
            return mav.MAV_RESULT_ACCEPTED, []   # AP sends the next due vessel, if any
        m = self._build(mid)
        return (mav.MAV_RESULT_ACCEPTED, [m]) if m is not None else (mav.MAV_RESULT_FAILED, [])

    def _cmd_request_caps(self, msg, p, *_):
        if p[0] == 1.0:
            return mav.MAV_RESULT_ACCEPTED, [self._autopilot_version()]
        return mav.MAV_RESULT_ACCEPTED, []

    def _cmd_get_home(self, msg, p, *_):
        return mav.MAV_RESULT_ACCEPTED, [self._home_position()]

    def _cmd_set_message_interval(self, msg, p, *_):
        """ArduPilot ``GCS_MAVLINK::set_message_interval``: -1 stops, 0 = default, < 1 ms -> 1 ms,
        > 60 s -> 60 s."""
        if not _finite(p[0], p[1]):
            self.stats.reject("nan_param")
            return mav.MAV_RESULT_DENIED, []
        mid, interval_us = int(p[0]), int(p[1])
        if mid not in PRODUCIBLE or mid in (ID_AUTOPILOT_VERSION,):
            self.send_statustext(mav.MAV_SEVERITY_INFO, f"No ap_message for mavlink id ({mid})")
            return mav.MAV_RESULT_DENIED, []
        if interval_us == 0:
            interval_s = self._default_intervals_s.get(mid, 0.0)
        elif interval_us == -1:
            interval_s = 0.0
        elif interval_us < 0:
            return mav.MAV_RESULT_DENIED, []
        elif interval_us < 1000:
            interval_s = 0.001
        else:
            interval_s = min(interval_us, 60_000_000) * 1e-6
        self.intervals_s[mid] = interval_s
        self._next_due.pop(mid, None)
        self._earliest_due = -math.inf
        return mav.MAV_RESULT_ACCEPTED, []

    def _cmd_get_message_interval(self, msg, p, *_):
        if not _finite(p[0]):
            self.stats.reject("nan_param")
            return mav.MAV_RESULT_DENIED, []
        mid = int(p[0])
        if mid not in PRODUCIBLE:
            return mav.MAV_RESULT_FAILED, [self._tx.mav.message_interval_encode(mid, 0)]
        interval = self.intervals_s.get(mid, 0.0)
        us = int(round(interval * 1e6)) if interval > 0 else -1
        return mav.MAV_RESULT_ACCEPTED, [self._tx.mav.message_interval_encode(mid, us)]

    def _cmd_change_speed(self, msg, p, *_):
        speed = p[1]
        if not _finite(speed):
            self.stats.reject("nan_param")
            return mav.MAV_RESULT_DENIED, []
        if str(self.ap.mode) not in AUTOPILOT_MODES:
            return mav.MAV_RESULT_FAILED, []   # Mode::set_desired_speed is false in MANUAL/HOLD
        if speed < 0:
            return mav.MAV_RESULT_ACCEPTED, []   # -1: "no change" (MAVLink spec)
        ok, _r = _ok_reason(self.ap.change_speed(float(speed)))
        return (mav.MAV_RESULT_ACCEPTED if ok else mav.MAV_RESULT_FAILED), []

    def _cmd_set_mission_current(self, msg, p, *_):
        if not _finite(p[0]):
            self.stats.reject("nan_param")
            return mav.MAV_RESULT_DENIED, []
        seq = int(p[0])
        if seq < 0 or not self._set_current(seq):
            return mav.MAV_RESULT_FAILED, []
        return mav.MAV_RESULT_ACCEPTED, [self._mission_current()]

    def _cmd_do_set_home(self, msg, p, lat_lon, latlon_e7):
        if p[0] == 1.0:
            f = self._own_fields()
            self.home_ned = (f["north"], f["east"])
            return mav.MAV_RESULT_ACCEPTED, [self._home_position()]
        lat, lon = lat_lon
        if not _finite(lat, lon) or abs(lat) > 90 or abs(lon) > 180 or (lat == 0 and lon == 0):
            self.stats.reject("bad_latlon")
            return mav.MAV_RESULT_FAILED, []
        self.home_ned = self._to_ned(float(lat), float(lon))
        return mav.MAV_RESULT_ACCEPTED, [self._home_position()]

    def _cmd_do_reposition(self, msg, p, lat_lon, latlon_e7):
        """Rover ``handle_command_int_do_reposition``."""
        change_mode = _finite(p[1]) and (int(p[1]) & mav.MAV_DO_REPOSITION_FLAGS_CHANGE_MODE)
        if str(self.ap.mode) != "GUIDED" and not change_mode:
            return mav.MAV_RESULT_DENIED, []
        lat, lon = lat_lon
        if not _finite(lat, lon) or abs(lat) > 90 or abs(lon) > 180 or (lat == 0 and lon == 0):
            self.stats.reject("bad_latlon")
            return mav.MAV_RESULT_DENIED, []
        if str(self.ap.mode) != "GUIDED":
            ok, _r = _ok_reason(self.ap.set_mode("GUIDED"))
            if not ok:
                return mav.MAV_RESULT_FAILED, []
        if _finite(p[0]) and p[0] > 0:
            self.ap.change_speed(float(p[0]))
        north, east = self._to_ned(float(lat), float(lon))
        self.ap.guided_position(north, east, self.now_s)
        return mav.MAV_RESULT_ACCEPTED, []

    # ------------------------------------------------------------------------------- GUIDED msgs
    def _speed_max(self) -> float:
        """Rover ``Mode::get_speed_default``: WP_SPEED, or CRUISE_SPEED when WP_SPEED is 0 (read from
        the autopilot's parameters: this runs on every setpoint, the whole table is not needed)."""
        params = self.ap.params
        wp = float(params.get("WP_SPEED", 0.0))
        if wp > 0:
            return wp
        return float(params.get("CRUISE_SPEED", 2.0))

    def _apply_targets(self, *, pos_ne, vx, vy, yaw, yaw_rate, mask, body_yaw=None) -> None:
        """The branch ladder of ``GCS_MAVLINK_Rover::handle_set_position_target_*``."""
        pos_ignore = bool(mask & POS_IGNORE)
        vel_ignore = bool(mask & VEL_IGNORE)
        acc_ignore = bool(mask & ACC_IGNORE)
        yaw_ignore = bool(mask & YAW_IGNORE)
        yaw_rate_ignore = bool(mask & YAW_RATE_IGNORE)
        now = self.now_s
        speed = 0.0
        course = 0.0
        if not vel_ignore:
            if not _finite(vx, vy):
                self.stats.reject("nan_velocity")
                return
            speed = min(math.hypot(vx, vy), self._speed_max())
            course = math.atan2(vy, vx)
            if body_yaw is not None:
                course += body_yaw
        if not yaw_ignore:
            if not _finite(yaw):
                self.stats.reject("nan_yaw")
                return
            course = float(yaw) + (body_yaw or 0.0)
        rate = 0.0
        if not yaw_rate_ignore:
            if not _finite(yaw_rate):
                self.stats.reject("nan_yaw_rate")
                return
            rate = float(yaw_rate)
        speed_dir = 1.0
        if not vel_ignore and (not yaw_ignore or not yaw_rate_ignore) and vx < 0:
            speed_dir = -1.0
        course = _wrap_2pi(course)
        if not pos_ignore:
            if pos_ne is None:
                return
            self.ap.guided_position(pos_ne[0], pos_ne[1], now)
        elif not vel_ignore and acc_ignore and yaw_ignore and yaw_rate_ignore:
            self.ap.guided_velocity(course, speed_dir * speed, now)
        elif not vel_ignore and acc_ignore and yaw_ignore and not yaw_rate_ignore:
            self.ap.guided_yaw_rate(rate, speed_dir * speed, now)
        elif not vel_ignore and acc_ignore and not yaw_ignore and yaw_rate_ignore:
            self.ap.guided_heading(course, speed_dir * speed, now)
        elif vel_ignore and acc_ignore and not yaw_ignore and yaw_rate_ignore:
            self.ap.guided_heading(course, 0.0, now)
        elif vel_ignore and acc_ignore and yaw_ignore and not yaw_rate_ignore:
            self.ap.guided_yaw_rate(rate, 0.0, now)
        else:
            self.stats.reject("unsupported_type_mask")

    def _on_set_position_target_global_int(self, msg: Any) -> None:
        if str(self.ap.mode) != "GUIDED":
            self.stats.reject("not_guided")
            return
        if msg.coordinate_frame not in GLOBAL_FRAMES:
            self.stats.reject("bad_frame")
            return
        pos_ne = None
        if not (msg.type_mask & POS_IGNORE):
            if not _valid_latlon_e7(msg.lat_int, msg.lon_int):
                self.stats.reject("bad_latlon")
                return
            pos_ne = self._to_ned(e7_to_deg(msg.lat_int), e7_to_deg(msg.lon_int))
        self._apply_targets(pos_ne=pos_ne, vx=msg.vx, vy=msg.vy, yaw=msg.yaw, yaw_rate=msg.yaw_rate,
                            mask=msg.type_mask)

    def _on_set_position_target_local_ned(self, msg: Any) -> None:
        if str(self.ap.mode) != "GUIDED":
            self.stats.reject("not_guided")
            return
        frame = msg.coordinate_frame
        if frame not in LOCAL_FRAMES:
            self.stats.reject("bad_frame")
            return
        f = self._own_fields()
        pos_ne = None
        if not (msg.type_mask & POS_IGNORE):
            if not _finite(msg.x, msg.y) or abs(msg.x) > 1e7 or abs(msg.y) > 1e7:
                self.stats.reject("bad_position")
                return
            if frame in (mav.MAV_FRAME_BODY_NED, mav.MAV_FRAME_BODY_OFFSET_NED):
                c, s = math.cos(f["heading"]), math.sin(f["heading"])
                pos_ne = (f["north"] + msg.x * c - msg.y * s, f["east"] + msg.x * s + msg.y * c)
            elif frame == mav.MAV_FRAME_LOCAL_OFFSET_NED:
                pos_ne = (f["north"] + msg.x, f["east"] + msg.y)
            else:   # MAV_FRAME_LOCAL_NED: offset from the EKF origin = the scenario origin
                pos_ne = (float(msg.x), float(msg.y))
        body_yaw = f["heading"] if frame in (mav.MAV_FRAME_BODY_NED, mav.MAV_FRAME_BODY_OFFSET_NED) else None
        self._apply_targets(pos_ne=pos_ne, vx=msg.vx, vy=msg.vy, yaw=msg.yaw, yaw_rate=msg.yaw_rate,
                            mask=msg.type_mask, body_yaw=body_yaw)

    def _on_set_attitude_target(self, msg: Any) -> None:
        """Rover ``handle_set_attitude_target``: speed = thrust x WP_SPEED; heading from q."""
        if str(self.ap.mode) != "GUIDED":
            self.stats.reject("not_guided")
            return
        if msg.type_mask & ATT_THROTTLE_IGNORE:
            self.stats.reject("throttle_ignored")
            return
        if not _finite(msg.thrust):
            self.stats.reject("nan_thrust")
            return
        thrust = min(max(float(msg.thrust), -1.0), 1.0)
        speed = self._speed_max() * thrust
        now = self.now_s
        if msg.type_mask & ATT_YAW_RATE_IGNORE:
            if not _finite(*msg.q) or all(abs(c) < 1e-12 for c in msg.q):
                self.stats.reject("bad_quaternion")
                return
            self.ap.guided_heading(_wrap_2pi(quaternion_yaw_rad(msg.q)), speed, now)
        else:
            if not _finite(msg.body_yaw_rate):
                self.stats.reject("nan_yaw_rate")
                return
            self.ap.guided_yaw_rate(float(msg.body_yaw_rate), speed, now)

    # ------------------------------------------------------------------------------ other msgs
    def _on_request_data_stream(self, msg: Any) -> None:
        """ArduPilot ``handle_request_data_stream``: start_stop 0 stops, 1 sets the group rate."""
        rate = float(msg.req_message_rate) if msg.start_stop == 1 else 0.0
        if msg.start_stop not in (0, 1):
            self.stats.reject("bad_start_stop")
            return
        if msg.req_stream_id == mav.MAV_DATA_STREAM_ALL:
            groups = list(DATA_STREAM_GROUPS.values())
        elif msg.req_stream_id in DATA_STREAM_GROUPS:
            groups = [DATA_STREAM_GROUPS[msg.req_stream_id]]
        else:
            self.stats.reject("bad_stream_id")
            return
        for g in groups:
            for mid in STREAM_GROUPS[g]:
                self.intervals_s[mid] = 1.0 / rate if rate > 0 else 0.0
                self._next_due.pop(mid, None)
        self._earliest_due = -math.inf

    def _on_timesync(self, msg: Any) -> None:
        if msg.tc1 == 0:
            self.send(self._tx.mav.timesync_encode(int(round(self.now_s * 1e9)), msg.ts1))

    def _on_autopilot_version_request(self, msg: Any) -> None:
        self.send(self._autopilot_version())

    def _on_heartbeat(self, msg: Any) -> None:
        pass   # a GCS / companion announcing itself; nothing to do

    def _on_ignore(self, msg: Any) -> None:
        pass

    # ----------------------------------------------------------------------------- mission proto
    def _mission_ack(self, msg_or_src, result: int, mission_type: int = 0) -> None:
        if isinstance(msg_or_src, tuple):
            s, c = msg_or_src
        else:
            s, c = msg_or_src.get_srcSystem(), msg_or_src.get_srcComponent()
        self.send(self._tx.mav.mission_ack_encode(s, c, result, mission_type))

    def _request_item(self, up: _Upload, now: float) -> None:
        s, c = up.src
        enc = self._tx.mav.mission_request_encode if up.legacy else self._tx.mav.mission_request_int_encode
        self.send(enc(s, c, up.next_seq, mav.MAV_MISSION_TYPE_MISSION))
        up.last_req_s = now

    def _on_mission_count(self, msg: Any) -> None:
        mt = getattr(msg, "mission_type", 0)
        if mt != mav.MAV_MISSION_TYPE_MISSION:
            self._mission_ack(msg, mav.MAV_MISSION_UNSUPPORTED, mt)
            return
        now = self.now_s
        if msg.count == 0:
            self.ap.clear_mission()
            self._upload = None
            self._mission_ack(msg, mav.MAV_MISSION_ACCEPTED)
            return
        if msg.count > 5000:
            self._mission_ack(msg, mav.MAV_MISSION_NO_SPACE)
            return
        src = (msg.get_srcSystem(), msg.get_srcComponent())
        if self._upload is not None and self._upload.src != src:
            self._mission_ack(msg, mav.MAV_MISSION_DENIED)   # one upload at a time (MissionItemProtocol)
            return
        self._upload = _Upload(count=int(msg.count), src=src, last_rx_s=now)
        self._request_item(self._upload, now)

    def _on_mission_item(self, msg: Any) -> None:
        up = self._upload
        mt = getattr(msg, "mission_type", 0)
        if up is None:
            self.stats.reject("mission_item_unexpected")
            return
        if mt != mav.MAV_MISSION_TYPE_MISSION:
            self._mission_ack(msg, mav.MAV_MISSION_UNSUPPORTED, mt)
            return
        legacy = msg.get_type() == "MISSION_ITEM"
        if (msg.get_srcSystem(), msg.get_srcComponent()) != up.src:
            self.stats.reject("mission_item_other_source")
            return
        if msg.seq != up.next_seq:
            if msg.seq < up.next_seq:
                return   # a duplicate of an item we already have (our request crossed it)
            self._mission_ack(msg, mav.MAV_MISSION_INVALID_SEQUENCE)
            return
        item, err = self._item_from_msg(msg, legacy)
        if err is not None:
            self._mission_ack(msg, err)
            self._upload = None
            return
        up.items.append(item)
        up.legacy = legacy
        now = self.now_s
        up.last_rx_s = now
        if up.next_seq >= up.count:
            self._upload = None
            self.ap.set_mission(up.items)
            self._mission_ack(msg, mav.MAV_MISSION_ACCEPTED)
            return
        self._request_item(up, now)

    def _item_from_msg(self, msg: Any, legacy: bool):
        from sim.autopilot import MissionItem   # the plant core's type

        cmd = int(msg.command)
        if cmd not in _KNOWN_MAV_CMDS:
            return None, mav.MAV_MISSION_UNSUPPORTED
        frame = int(msg.frame)
        needs_position = cmd == mav.MAV_CMD_NAV_WAYPOINT or frame in GLOBAL_FRAMES
        if legacy:   # MISSION_ITEM: lat/lon as float degrees; stored as degE7 like MISSION_ITEM_INT
            if needs_position and not _finite(msg.x):
                return None, mav.MAV_MISSION_INVALID_PARAM5_X
            if needs_position and not _finite(msg.y):
                return None, mav.MAV_MISSION_INVALID_PARAM6_Y
            x_e7 = deg_to_e7(msg.x) if _finite(msg.x) and abs(msg.x) < 1e3 else 0
            y_e7 = deg_to_e7(msg.y) if _finite(msg.y) and abs(msg.y) < 1e3 else 0
        else:
            x_e7, y_e7 = int(msg.x), int(msg.y)
        north = east = 0.0
        if needs_position:
            if frame not in GLOBAL_FRAMES:
                return None, mav.MAV_MISSION_UNSUPPORTED_FRAME
            if abs(x_e7) > 900000000:
                return None, mav.MAV_MISSION_INVALID_PARAM5_X
            if abs(y_e7) > 1800000000:
                return None, mav.MAV_MISSION_INVALID_PARAM6_Y
            north, east = self._to_ned(e7_to_deg(x_e7), e7_to_deg(y_e7))
        z = float(msg.z) if _finite(msg.z) else 0.0
        item = MissionItem(seq=int(msg.seq), command=cmd, north_m=north, east_m=east, frame=frame,
                           param1=float(msg.param1), param2=float(msg.param2), param3=float(msg.param3),
                           param4=float(msg.param4), x=x_e7, y=y_e7, z=z, autocontinue=int(msg.autocontinue))
        return item, None

    def _mission_timeouts(self, now: float) -> None:
        up = self._upload
        if up is None:
            return
        if now - up.last_rx_s > MISSION_UPLOAD_TIMEOUT_S:
            self._mission_ack(up.src, mav.MAV_MISSION_OPERATION_CANCELLED)
            self._upload = None
            self.stats.reject("mission_upload_timeout")
            return
        if now - up.last_req_s > MISSION_REQUEST_RETRY_S:
            self._request_item(up, now)

    def _on_mission_request_list(self, msg: Any) -> None:
        mt = getattr(msg, "mission_type", 0)
        if mt != mav.MAV_MISSION_TYPE_MISSION:
            self._mission_ack(msg, mav.MAV_MISSION_UNSUPPORTED, mt)
            return
        n = max(self._mission_len(), 1)   # ArduPilot always has HOME at seq 0
        self.send(self._tx.mav.mission_count_encode(msg.get_srcSystem(), msg.get_srcComponent(), n,
                                                    mav.MAV_MISSION_TYPE_MISSION))

    def _on_mission_request(self, msg: Any) -> None:
        mt = getattr(msg, "mission_type", 0)
        if mt != mav.MAV_MISSION_TYPE_MISSION:
            self._mission_ack(msg, mav.MAV_MISSION_UNSUPPORTED, mt)
            return
        legacy = msg.get_type() == "MISSION_REQUEST"
        items = list(self.ap.mission) if self._mission_len() else []
        n = max(len(items), 1)
        seq = int(msg.seq)
        if seq < 0 or seq >= n:
            self._mission_ack(msg, mav.MAV_MISSION_INVALID_SEQUENCE)
            return
        s, c = msg.get_srcSystem(), msg.get_srcComponent()
        current = 1 if seq == int(getattr(self.ap, "current_seq", 0)) else 0
        if items:
            it = items[seq]
            frame, cmd = int(it.frame), int(it.command)
            p1, p2, p3, p4 = it.param1, it.param2, it.param3, it.param4
            x, y, z, ac = int(it.x), int(it.y), float(it.z), int(it.autocontinue)
        else:   # no mission: HOME only
            lat, lon = self._latlon(*self.home_ned)
            frame, cmd = mav.MAV_FRAME_GLOBAL, mav.MAV_CMD_NAV_WAYPOINT
            p1 = p2 = p3 = p4 = 0.0
            x, y, z, ac = deg_to_e7(lat), deg_to_e7(lon), 0.0, 1
        if legacy:
            self.send(self._tx.mav.mission_item_encode(s, c, seq, frame, cmd, current, ac, p1, p2, p3, p4,
                                                       e7_to_deg(x), e7_to_deg(y), z, mav.MAV_MISSION_TYPE_MISSION))
        else:
            self.send(self._tx.mav.mission_item_int_encode(s, c, seq, frame, cmd, current, ac, p1, p2, p3,
                                                           p4, x, y, z, mav.MAV_MISSION_TYPE_MISSION))

    def _on_mission_clear_all(self, msg: Any) -> None:
        mt = getattr(msg, "mission_type", 0)
        if mt not in (mav.MAV_MISSION_TYPE_MISSION, mav.MAV_MISSION_TYPE_ALL):
            self._mission_ack(msg, mav.MAV_MISSION_UNSUPPORTED, mt)
            return
        self.ap.clear_mission()
        self._upload = None
        self._mission_ack(msg, mav.MAV_MISSION_ACCEPTED, mt)

    def _set_current(self, seq: int) -> bool:
        res = self.ap.set_current(seq)
        return bool(res) if res is not None else True

    def _on_mission_set_current(self, msg: Any) -> None:
        if self._set_current(int(msg.seq)):
            self.send(self._mission_current())
        else:
            self.stats.reject("bad_mission_seq")
            self.send_statustext(mav.MAV_SEVERITY_WARNING, f"Mission: set current {msg.seq} failed")

    def _on_mission_ack(self, msg: Any) -> None:
        pass   # end of a download

    # --------------------------------------------------------------------------------- tables
    _HANDLERS = {
        "HEARTBEAT": _on_heartbeat,
        "COMMAND_LONG": _on_command_long,
        "COMMAND_INT": _on_command_int,
        "SET_MODE": _on_set_mode,
        "PARAM_REQUEST_LIST": _on_param_request_list,
        "PARAM_REQUEST_READ": _on_param_request_read,
        "PARAM_SET": _on_param_set,
        "REQUEST_DATA_STREAM": _on_request_data_stream,
        "SET_POSITION_TARGET_GLOBAL_INT": _on_set_position_target_global_int,
        "SET_POSITION_TARGET_LOCAL_NED": _on_set_position_target_local_ned,
        "SET_ATTITUDE_TARGET": _on_set_attitude_target,
        "MISSION_COUNT": _on_mission_count,
        "MISSION_ITEM_INT": _on_mission_item,
        "MISSION_ITEM": _on_mission_item,
        "MISSION_REQUEST_LIST": _on_mission_request_list,
        "MISSION_REQUEST_INT": _on_mission_request,
        "MISSION_REQUEST": _on_mission_request,
        "MISSION_CLEAR_ALL": _on_mission_clear_all,
        "MISSION_SET_CURRENT": _on_mission_set_current,
        "MISSION_ACK": _on_mission_ack,
        "TIMESYNC": _on_timesync,
        "AUTOPILOT_VERSION_REQUEST": _on_autopilot_version_request,
        "SYSTEM_TIME": _on_ignore,
        "COMMAND_ACK": _on_ignore,
    }


def _cmd_table() -> dict[int, Any]:
    V = MavlinkVehicle
    return {
        mav.MAV_CMD_COMPONENT_ARM_DISARM: V._cmd_arm,
        mav.MAV_CMD_DO_SET_MODE: V._cmd_do_set_mode,
        mav.MAV_CMD_REQUEST_MESSAGE: V._cmd_request_message,
        mav.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES: V._cmd_request_caps,
        mav.MAV_CMD_GET_HOME_POSITION: V._cmd_get_home,
        mav.MAV_CMD_SET_MESSAGE_INTERVAL: V._cmd_set_message_interval,
        mav.MAV_CMD_GET_MESSAGE_INTERVAL: V._cmd_get_message_interval,
        mav.MAV_CMD_DO_CHANGE_SPEED: V._cmd_change_speed,
        mav.MAV_CMD_DO_SET_MISSION_CURRENT: V._cmd_set_mission_current,
        mav.MAV_CMD_DO_SET_HOME: V._cmd_do_set_home,
        mav.MAV_CMD_DO_REPOSITION: V._cmd_do_reposition,
        mav.MAV_CMD_NAV_RETURN_TO_LAUNCH: V._mode_command("RTL"),
        mav.MAV_CMD_MISSION_START: V._mode_command("AUTO"),
    }


MavlinkVehicle._COMMANDS = _cmd_table()


# ---------------------------------------------------------------------------------------------------
# helpers


def _ok_reason(res: Any) -> tuple[bool, str]:
    if isinstance(res, tuple):
        return bool(res[0]), str(res[1]) if len(res) > 1 else ""
    if res is None:
        return True, ""
    return bool(res), ""


def _param_name(raw: Any) -> str:
    if isinstance(raw, bytes):
        raw = raw.decode("ascii", "replace")
    return str(raw).split("\x00", 1)[0].strip()


def _b(v: Any, n: int) -> bytes:
    if isinstance(v, bytes):
        return v[:n]
    return str(v or "").encode("ascii", "replace")[:n]


def _ais_fields_of(rep: Any) -> dict | None:
    """The AIS_VESSEL field dict carried by an AIS report, whatever its container."""
    for key in ("mavlink", "ais_vessel", "mavlink_fields", "fields"):
        if isinstance(rep, dict) and isinstance(rep.get(key), dict):
            return rep[key]
        val = getattr(rep, key, None)
        if isinstance(val, dict):
            return val
    if isinstance(rep, dict) and "MMSI" in rep:
        return rep
    return None


__all__ = ["MavlinkVehicle", "VehicleStats", "MODE_NUMBERS", "STREAM_GROUPS", "quaternion_yaw_rad",
           "POS_IGNORE", "VEL_IGNORE", "ACC_IGNORE", "YAW_IGNORE", "YAW_RATE_IGNORE"]
