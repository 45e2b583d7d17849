"""External (Zenoh ``tracks_in``) tracks into the track table (:mod:`service.tracks`): the UNIX
stamp mapped onto the autopilot clock (future stamps refused), plausibility, the own-ship check of
a track carrying an MMSI (it then joins that vessel's entry, at the lowest default priority)."""

from __future__ import annotations

import math
from typing import Any

from service.tracktable.model import _Kin


class ExternalIngestMixin:
    """External tracks (:class:`protocols.schemas.ExternalTrack`) into
    :class:`service.tracks.TrackTable`."""

    def update_external_stamped(self, track: Any, now_s: float, wall_now_unix_s: float) -> bool:
        """:meth:`update_external` with the track's UNIX ``stamp_unix_s`` mapped onto the
        autopilot clock: ``report_s = now_s - (wall_now_unix_s - stamp_unix_s)``; a stamp more
        than ``future_tolerance_s`` in the future is rejected (``future_stamp``)."""
        try:
            age_s = float(wall_now_unix_s) - float(track.stamp_unix_s)
            if not math.isfinite(age_s):
                raise ValueError("non-finite stamp")
        except (AttributeError, TypeError, ValueError):
            self._count("invalid")
            return False
        if age_s < -self.future_tolerance_s:
            self._count("future_stamp")
            return False
        return self.update_external(track, float(now_s) - max(0.0, age_s))

    def update_external(self, track: Any, report_s: float) -> bool:
        """An external (Zenoh) track (:class:`protocols.schemas.ExternalTrack`), measured at
        ``report_s`` on the autopilot clock (the daemon converts its UNIX stamp to an age)."""
        try:
            course, speed = track.course_speed()
            mmsi = getattr(track, "mmsi", None)
            mmsi = int(mmsi) if mmsi is not None else None
            key = f"mmsi:{mmsi}" if mmsi is not None else f"ext:{track.id}"
            if track.lat_deg is not None:
                lat, lon, n, e_ = float(track.lat_deg), float(track.lon_deg), None, None
            else:
                lat, lon, n, e_ = None, None, float(track.north_m), float(track.east_m)
            if not all(math.isfinite(x) for x in (course, speed, report_s)):
                raise ValueError("non-finite")
            length = float(track.length_m) if getattr(track, "length_m", None) else None
            beam = float(track.beam_m) if getattr(track, "beam_m", None) else None
        except (AttributeError, TypeError, ValueError):
            self._count("invalid")
            return False
        if speed > self.max_target_speed_mps:
            self._count("implausible_speed")
            return False
        ne = self._ned(lat, lon, n, e_)
        if mmsi is not None:
            vel = (speed * math.cos(course), speed * math.sin(course))
            if self._own_check(mmsi, False, ne, report_s, vel) != "target":
                return False

        def make() -> _Kin:
            entry = self._entries[key]
            if length:
                entry.ext_length_m = length
            if beam:
                entry.ext_beam_m = beam
            return _Kin("zenoh", float(report_s), lat, lon, n, e_, course, speed, None, False)

        return self._store(key, mmsi, "zenoh", report_s, ne, None, None, make)
