"""MMSI and position straight from an AIS payload's bits (ITU-R M.1371-5 message layouts), without a
full decode: what :class:`protocols.nmea.AisIngest`'s ``position_gate`` is asked about, so a
national feed's far traffic costs a few bit shifts instead of a pyais decode.  Pure."""

from __future__ import annotations

_ARMOR_BITS = {c: format((c - 48) - 8 if c - 48 > 40 else c - 48, "06b") for c in range(48, 120)}
"""str.translate table: payload character -> its six bits as '0'/'1' text (IEC 61162 armouring)."""

_LON_LAT_AT = {1: (61, 89), 2: (61, 89), 3: (61, 89), 18: (57, 85)}
"""First bit of the longitude (28 bits) and latitude (27 bits) fields, by message type."""

POSITION_TYPES = frozenset(_LON_LAT_AT)


def mmsi_lat_lon(payload: str, msg_type: int) -> tuple[int, float, float] | None:
    """``(mmsi, lat_deg, lon_deg)`` of a type 1/2/3/18 payload of at least 120 bits (armoured,
    already checked), rounded to 6 decimals as pyais does; ``None`` if the MMSI or the position is
    not valid or not available (91 / 181): the full decode then counts why."""
    lon_at, lat_at = _LON_LAT_AT[msg_type]
    v = int(payload[:20].translate(_ARMOR_BITS), 2)      # bits 0-119: type, repeat, MMSI, ..., lon, lat
    mmsi = (v >> (120 - 38)) & 0x3FFFFFFF
    lon = (v >> (120 - lon_at - 28)) & 0xFFFFFFF
    lat = (v >> (120 - lat_at - 27)) & 0x7FFFFFF
    lon_deg = round((lon - (1 << 28) if lon & (1 << 27) else lon) / 600_000.0, 6)
    lat_deg = round((lat - (1 << 27) if lat & (1 << 26) else lat) / 600_000.0, 6)
    if not (0 < mmsi <= 999_999_999 and -90.0 <= lat_deg <= 90.0 and -180.0 <= lon_deg <= 180.0):
        return None
    return mmsi, lat_deg, lon_deg
