"""The PARAM protocol of the plant (sans-I/O): the autopilot's parameters, SYSID_*, and SIM_* ones.

Every value is MAV_PARAM_TYPE_REAL32.  The table is, in order: the autopilot's numeric parameters
(``Autopilot.params``, set through ``Autopilot.set_param``), ``SYSID_THISMAV`` (read-only: it needs a
reboot in ArduPilot) and ``SYSID_MYGCS``, then the plant-side parameters registered with
:meth:`ParamServer.register` (like ArduPilot SITL's ``SIM_*``; read-only without a setter, so a
PARAM_SET is answered with the unchanged value and counted as ``param_readonly``).
"""

from __future__ import annotations

from typing import Any, Callable

from protocols.mavlink import mav
from sim.mav_common import finite


def param_name(raw: Any) -> str:
    if isinstance(raw, bytes):
        raw = raw.decode("ascii", "replace")
    return str(raw).split("\x00", 1)[0].strip()


class ParamServer:
    """Parameter table and the PARAM_* handlers.  Each handler returns the messages to send and
    whether they go to every link (a PARAM_SET's answer, as ArduPilot) or back to the asker."""

    def __init__(self, ap: Any, mk: Any, system_id: int, reject: Callable[[str], None]) -> None:
        self.ap = ap
        self.mk = mk
        self._reject = reject
        self._extra: dict[str, float] = {"SYSID_THISMAV": float(system_id), "SYSID_MYGCS": 255.0}
        self._registered: dict[str, tuple[Callable[[], float], Callable[[float], Any] | None]] = {}

    def register(self, name: str, getter: Callable[[], float],
                 setter: Callable[[float], Any] | None = None) -> None:
        if len(name) > 16:
            raise ValueError("MAVLink parameter names are at most 16 characters")
        self._registered[name] = (getter, setter)

    def table(self) -> dict[str, float]:
        """Name -> value, in the order the PARAM protocol indexes them."""
        table = {k: float(v) for k, v in self.ap.params.items() if len(k) <= 16}
        for k, v in self._extra.items():
            table.setdefault(k, v)
        for k, (getter, _setter) in self._registered.items():
            try:
                table.setdefault(k, float(getter()))
            except Exception:      # a plant-side getter that fails hides the parameter
                continue
        return table

    def set(self, name: str, value: float) -> bool:
        if name in self.ap.params:
            return self.ap.set_param(name, value) is not False
        if name in self._registered:
            setter = self._registered[name][1]
            if setter is None:
                return False
            try:
                return setter(value) is not False
            except (ValueError, TypeError):
                return False
        if name in self._extra and name != "SYSID_THISMAV":
            self._extra[name] = value
            return True
        return False

    def _value(self, name: str, table: dict[str, float]) -> Any:
        names = list(table)
        return self.mk.param_value_encode(name.encode("ascii"), table[name], mav.MAV_PARAM_TYPE_REAL32,
                                          len(names), names.index(name))

    def request_list(self, msg: Any) -> list[Any]:
        table = self.table()
        return [self._value(name, table) for name in table]

    def request_read(self, msg: Any) -> list[Any]:
        table = self.table()
        names = list(table)
        if msg.param_index >= 0:
            if msg.param_index >= len(names):
                self._reject("param_index")
                return []
            name = names[msg.param_index]
        else:
            name = param_name(msg.param_id)
            if name not in table:
                self._reject("param_unknown")
                return []
        return [self._value(name, table)]

    def param_set(self, msg: Any) -> list[Any]:
        name = param_name(msg.param_id)
        value = float(msg.param_value)
        if not finite(value):
            self._reject("param_nan")
            return []
        if name not in self.table():
            self._reject("param_unknown")
            return []
        if not self.set(name, value):
            self._reject("param_readonly")
        return [self._value(name, self.table())]
