"""A tiny fake ArduPilot Rover for the service's tests, written on the protocols.mavlink codec.

Listens (``tcpin`` or ``udpin`` on 127.0.0.1, port picked by the OS), sends HEARTBEAT, answers
COMMAND_LONG with COMMAND_ACK (with scriptable faults), changes mode on MAV_CMD_DO_SET_MODE, records
MAV_CMD_SET_MESSAGE_INTERVAL requests and streams the requested messages in *its own* time, which
may run ``time_scale`` times faster than the wall clock (a sped-up SITL).  In GUIDED it follows the
velocity setpoints at once (no dynamics); otherwise it sails at ``mission_velocity``.  It can send
AIS_VESSEL for scripted targets, reboot (time_boot_ms back to 0) and go silent.

Not a plant: the lead's end-to-end tests use ``sim/``.
"""

from __future__ import annotations

import asyncio
import math
import time

from protocols.geo import LocalFrame, deg_to_e7
from protocols.mavlink import mav
from protocols.mavlink.codec import MavCodec
from protocols.mavlink.endpoints import open_endpoint
from protocols.netutil import cancel_and_wait

AUTO, GUIDED, MANUAL, HOLD = 10, 15, 0, 4


class FakeAutopilot:
    def __init__(self, *, sysid=1, compid=1, mode=AUTO, armed=True, time_scale=1.0,
                 hb_period_s=0.05, tick_s=0.01, origin=(59.9, 10.7), mission_velocity=(3.0, 0.0),
                 boot_ms=10_000, vehicle_type=None):
        self.sysid, self.compid = sysid, compid
        self.codec = MavCodec(sysid, compid)
        self.rx: dict[str, MavCodec] = {}
        self.mode = mode
        self.armed = armed
        self.time_scale = time_scale
        self.hb_period_s = hb_period_s
        self.tick_s = tick_s
        self.frame = LocalFrame(*origin)
        self.north_m = 0.0
        self.east_m = 0.0
        self.mission_velocity = mission_velocity
        self.velocity = mission_velocity
        self.boot_s = boot_ms / 1000.0
        self.vehicle_type = mav.MAV_TYPE_SURFACE_BOAT if vehicle_type is None else vehicle_type
        self.wp_speed = 2.5
        self.cruise_speed = 4.0
        # behaviour switches
        self.silent = False            # no heartbeats, no telemetry
        self.drop_acks: dict[int, int] = {}   # command id -> how many ACKs to swallow
        self.deny_modes: set[int] = set()
        self.ignore_modes: set[int] = set()   # ACK accepted but never switch
        self.answer_params = True
        # records
        self.received: list = []
        self.commands: list = []
        self.intervals_us: dict[int, float] = {}
        self.setpoints: list = []
        self.statustexts: list[str] = []
        self.mode_log: list[tuple[float, int]] = []
        self.targets: list[dict] = []          # AIS_VESSEL targets: mmsi, north_m, east_m, course_deg, speed_mps
        self.ais_period_s = 1.0
        self._next_due: dict[int, float] = {}
        self._ep = None
        self._tasks: list[asyncio.Task] = []
        self._last_wall = None

    # -- lifecycle --------------------------------------------------------------------------------
    async def start(self, kind="tcpin") -> str:
        self._ep = await open_endpoint(f"{kind}:127.0.0.1:0", self._on_data)
        loop = asyncio.get_running_loop()
        self._tasks = [loop.create_task(self._hb_loop()), loop.create_task(self._sim_loop())]
        port = self._ep.local_port
        return f"{'tcp' if kind == 'tcpin' else 'udpout'}:127.0.0.1:{port}"

    async def close(self):
        await cancel_and_wait(self._tasks)
        if self._ep is not None:
            await self._ep.close()

    @property
    def peer_count(self):
        return self._ep.peer_count if self._ep else 0

    def send(self, msg):
        if self._ep is not None:
            self._ep.send(self.codec.encode(msg))

    def send_raw(self, data: bytes):
        if self._ep is not None:
            self._ep.send(data)

    def reboot(self):
        self.boot_s = 0.0
        self._next_due.clear()

    def time_boot_ms(self) -> int:
        return int(self.boot_s * 1000)

    # -- receive ------------------------------------------------------------------------------------
    def _on_data(self, data: bytes, peer: str):
        codec = self.rx.setdefault(peer, MavCodec(self.sysid, self.compid))
        for msg in codec.feed(data):
            self.received.append(msg)
            t = msg.get_type()
            if t == "COMMAND_LONG":
                self._on_command(msg)
            elif t == "SET_POSITION_TARGET_GLOBAL_INT":
                self.setpoints.append((self.boot_s, msg))
                if self.mode == GUIDED and msg.type_mask == 3527:
                    self.velocity = (msg.vx, msg.vy)
            elif t == "STATUSTEXT":
                self.statustexts.append(msg.text)
            elif t == "PARAM_REQUEST_READ" and self.answer_params:
                params = {"WP_SPEED": self.wp_speed, "CRUISE_SPEED": self.cruise_speed}
                if msg.param_id in params:
                    self.send(self.codec.mav.param_value_encode(msg.param_id.encode(), params[msg.param_id],
                                                                mav.MAV_PARAM_TYPE_REAL32, 2, 0))

    def _on_command(self, msg):
        self.commands.append(msg)
        cmd = msg.command
        result = mav.MAV_RESULT_ACCEPTED
        if cmd == mav.MAV_CMD_SET_MESSAGE_INTERVAL:
            self.intervals_us[int(msg.param1)] = msg.param2
            self._next_due.pop(int(msg.param1), None)
        elif cmd == mav.MAV_CMD_DO_SET_MODE:
            want = int(msg.param2)
            if want in self.deny_modes:
                result = mav.MAV_RESULT_DENIED
            elif want not in self.ignore_modes:
                if want != self.mode:
                    self.mode_log.append((self.boot_s, want))
                self.mode = want
                if want != GUIDED:
                    self.velocity = self.mission_velocity
        else:
            result = mav.MAV_RESULT_UNSUPPORTED
        if self.drop_acks.get(cmd, 0) > 0:
            self.drop_acks[cmd] -= 1
            return
        self.send(self.codec.mav.command_ack_encode(cmd, result, 0, 0, msg.get_srcSystem(),
                                                    msg.get_srcComponent()))
        if cmd == mav.MAV_CMD_DO_SET_MODE:
            self._heartbeat()  # ArduPilot's heartbeat follows soon; send it at once

    # -- send -------------------------------------------------------------------------------------
    def _heartbeat(self):
        if self.silent:
            return
        base = mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (mav.MAV_MODE_FLAG_SAFETY_ARMED if self.armed else 0)
        self.send(self.codec.mav.heartbeat_encode(self.vehicle_type, mav.MAV_AUTOPILOT_ARDUPILOTMEGA,
                                                  base, self.mode, mav.MAV_STATE_ACTIVE))

    async def _hb_loop(self):
        while True:
            self._heartbeat()
            await asyncio.sleep(self.hb_period_s)

    def lat_lon_e7(self, north_m, east_m):
        lat, lon = self.frame.to_geodetic(north_m, east_m)
        return deg_to_e7(lat), deg_to_e7(lon)

    def _stream(self, msg_id: int):
        tb = self.time_boot_ms()
        vn, ve = self.velocity
        if msg_id == mav.MAVLINK_MSG_ID_GLOBAL_POSITION_INT:
            lat, lon = self.lat_lon_e7(self.north_m, self.east_m)
            hdg = int(round(math.degrees(math.atan2(ve, vn)) % 360 * 100)) % 36000
            self.send(self.codec.mav.global_position_int_encode(
                tb, lat, lon, 0, 0, int(round(vn * 100)), int(round(ve * 100)), 0, hdg))
        elif msg_id == mav.MAVLINK_MSG_ID_ATTITUDE:
            yaw = math.atan2(ve, vn)
            self.send(self.codec.mav.attitude_encode(tb, 0.0, 0.0, yaw, 0.0, 0.0, 0.0))
        elif msg_id == mav.MAVLINK_MSG_ID_VFR_HUD:
            self.send(self.codec.mav.vfr_hud_encode(math.hypot(vn, ve), math.hypot(vn, ve),
                                                    int(math.degrees(math.atan2(ve, vn)) % 360), 0, 0, 0))
        elif msg_id == mav.MAVLINK_MSG_ID_SYSTEM_TIME:
            self.send(self.codec.mav.system_time_encode(int(time.time() * 1e6), tb))
        elif msg_id == mav.MAVLINK_MSG_ID_AIS_VESSEL:
            for tg in self.targets:
                lat, lon = self.lat_lon_e7(tg["north_m"], tg["east_m"])
                flags = 2 | 4
                self.send(self.codec.mav.ais_vessel_encode(
                    tg["mmsi"], lat, lon, int(tg["course_deg"] * 100) % 36000, 65535,
                    int(tg["speed_mps"] * 100), 0, 0, 0, 0, 0, 0, 0, b"", b"", 0, flags))

    async def _sim_loop(self):
        self._last_wall = time.monotonic()
        while True:
            await asyncio.sleep(self.tick_s)
            now = time.monotonic()
            dt = (now - self._last_wall) * self.time_scale
            self._last_wall = now
            self.boot_s += dt
            vn, ve = self.velocity
            self.north_m += vn * dt
            self.east_m += ve * dt
            for tg in self.targets:
                c = math.radians(tg["course_deg"])
                tg["north_m"] += tg["speed_mps"] * math.cos(c) * dt
                tg["east_m"] += tg["speed_mps"] * math.sin(c) * dt
            if self.silent:
                continue
            for msg_id, us in list(self.intervals_us.items()):
                if us <= 0:
                    continue
                due = self._next_due.get(msg_id, self.boot_s)
                if self.boot_s >= due:
                    self._stream(msg_id)
                    self._next_due[msg_id] = max(due + us / 1e6, self.boot_s)
