"""The report's plots (matplotlib, Agg backend): a chart of the encounter with snapshot panels like the
paper's Fig 10, and course / speed over time like its Fig 11.

* One identity per target: the service's track id (``mmsi:412000002``) and the plant's ground truth
  (``OBSTACLE 2``, MMSI 412000002) are matched by MMSI, named ``OBSTACLE 2 (412000002)`` and drawn in
  one colour (ground truth solid, service view dashed).  The own ship is black (ground truth) with the
  stretches where the service steered (GUIDED) overdrawn in a wide translucent band.
* The chart is cropped to the encounter: the own track plus wherever a target came within
  ``CROP_RANGE_M`` of the own ship, with a margin; far legs are clipped, not scaled in.
* Time ticks every 30 s along every track (labelled on the own ship's).
* Snapshot panels at up to 4 instants (takeover, closest approach, hand-back, end): positions, headings
  as arrows, safety circles round the targets, the last 60 s of track.
* Course is not drawn while the speed over ground is below ``MIN_SOG_FOR_COURSE_MPS`` (a stopped boat's
  course over ground is noise); commanded (steps), decided (thin dashed) and actual (ground truth
  line, service samples as dots) have distinct styles.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

CROP_RANGE_M = 800.0
TICK_S = 30.0
MIN_SOG_FOR_COURSE_MPS = 0.5
TRAIL_S = 60.0
_PALETTE = ["tab:blue", "tab:orange", "tab:green", "tab:purple", "tab:brown", "tab:pink", "tab:olive",
            "tab:cyan", "goldenrod", "slateblue"]
_OWN = "black"
_STEER = "tab:red"


def _mmsi_of(track_id: str) -> int | None:
    kind, sep, rest = str(track_id).partition(":")
    if sep and kind.lower() == "mmsi" and rest.isdigit():
        return int(rest)
    return None


class _Tracks:
    """Own ship and targets on the service's clock and frame: ground truth if present, else the
    service's view; keyed by one identity per target."""

    def __init__(self, run: Any, truth_shift: tuple[float, float], truth_offset_s: float) -> None:
        recs = run.decisions
        self.radius = recs[-1].get("safety_radius_m") or 50.0
        self.own_svc = [(r["t_s"], r["own"]["east_m"], r["own"]["north_m"], r["state"]) for r in recs]
        self.svc: dict[Any, list] = {}
        self.names: dict[Any, str] = {}
        for r in recs:
            for t in r.get("targets", []):
                key = _mmsi_of(t["id"]) or t["id"]
                self.svc.setdefault(key, []).append((r["t_s"], t["east_m"], t["north_m"], t.get("course_deg")))
                self.names.setdefault(key, f"MMSI {key}" if isinstance(key, int) else str(key))
        dn, de = truth_shift
        self.own: list[tuple] = []
        self.truth: dict[Any, list] = {}
        for x in run.truth:
            t = x["t_s"] + truth_offset_s
            o = x["own"]
            self.own.append((t, o["east_m"] + de, o["north_m"] + dn, o.get("heading_deg")))
            for tg in x.get("targets", []):
                key = tg.get("mmsi") or tg.get("name")
                self.truth.setdefault(key, []).append((t, tg["east_m"] + de, tg["north_m"] + dn, tg.get("course_deg")))
                if tg.get("name") and tg.get("mmsi"):
                    self.names[key] = f"{tg['name']} ({tg['mmsi']})"
                else:
                    self.names.setdefault(key, str(key))
        if not self.own:   # no ground truth: the service's view of the own ship
            self.own = [(t, e, n, r["own"].get("heading_deg")) for (t, e, n, _), r in zip(self.own_svc, recs)]
        self.keys = sorted(set(self.svc) | set(self.truth), key=str)
        self.colour = {k: _PALETTE[i % len(_PALETTE)] for i, k in enumerate(self.keys)}

    def target(self, key) -> list:
        return self.truth.get(key) or self.svc.get(key) or []

    def at(self, pts: list, t: float):
        """The sample of ``pts`` nearest in time to ``t`` (None if > 1 s away)."""
        if not pts:
            return None
        lo, hi = 0, len(pts) - 1
        while lo < hi:
            mid = (lo + hi) // 2
            if pts[mid][0] < t:
                lo = mid + 1
            else:
                hi = mid
        best = min((pts[i] for i in (lo - 1, lo) if 0 <= i < len(pts)), key=lambda p: abs(p[0] - t))
        return best if abs(best[0] - t) <= 1.0 else None

    def extent(self) -> tuple[float, float, float, float]:
        xs = [p[1] for p in self.own]
        ys = [p[2] for p in self.own]
        for k in self.keys:
            for p in self.target(k):
                o = self.at(self.own, p[0])
                if o is not None and math.hypot(p[1] - o[1], p[2] - o[2]) <= CROP_RANGE_M:
                    xs.append(p[1])
                    ys.append(p[2])
        x0, x1, y0, y1 = min(xs), max(xs), min(ys), max(ys)
        m = max(0.12 * max(x1 - x0, y1 - y0), 2.0 * self.radius)
        x0, x1, y0, y1 = x0 - m, x1 + m, y0 - m, y1 + m
        w, h = x1 - x0, y1 - y0          # not narrower than 3:5 either way (a straight run is a strip)
        if w < 0.6 * h:
            x0, x1 = 0.5 * (x0 + x1) - 0.3 * h, 0.5 * (x0 + x1) + 0.3 * h
        elif h < 0.6 * w:
            y0, y1 = 0.5 * (y0 + y1) - 0.3 * w, 0.5 * (y0 + y1) + 0.3 * w
        return x0, x1, y0, y1


def _instants(run: Any, tr: _Tracks) -> list[tuple[float, str]]:
    recs = run.decisions
    states = [(r["t_s"], r["state"]) for r in recs]
    out: list[tuple[float, str]] = []
    take = next((t for t, s in states if s in ("engaging", "avoid")), None)
    if take is not None:
        out.append((take, "takeover"))
    best = None
    for k in tr.keys:
        for p in tr.target(k):
            o = tr.at(tr.own, p[0])
            if o is not None:
                d = math.hypot(p[1] - o[1], p[2] - o[2])
                if best is None or d < best[0]:
                    best = (d, p[0])
    if best is not None:
        out.append((best[1], f"closest {best[0]:.0f} m"))
    back = next((t for t, s in states if s == "resuming"), None)
    if back is not None:
        out.append((back, "hand-back"))
    if take is not None and best is not None and best[1] - take > 20.0:
        out.append((0.5 * (take + best[1]), "avoiding"))
    if len(out) < 4:
        out.append((recs[-1]["t_s"], "end"))
    out.sort()
    dedup: list[tuple[float, str]] = []
    for t, label in out:
        if dedup and t - dedup[-1][0] < 5.0:
            continue
        dedup.append((t, label))
    return dedup[:4]


def _arrow(ax, x, y, course_deg, length, colour) -> None:
    if course_deg is None:
        return
    a = math.radians(course_deg)
    ax.annotate("", xy=(x + length * math.sin(a), y + length * math.cos(a)), xytext=(x, y),
                arrowprops=dict(arrowstyle="-|>", color=colour, lw=1.2))


def _time_ticks(ax, pts: list, colour: str, label: bool) -> None:
    if not pts:
        return
    t_next = math.ceil(pts[0][0] / TICK_S) * TICK_S
    last = None
    for p in pts:
        if p[0] + 1e-6 >= t_next:
            ax.plot(p[1], p[2], "o", ms=3.5, color=colour, mec="white", mew=0.5, zorder=4)
            if label and (last is None or math.hypot(p[1] - last[0], p[2] - last[1]) > 40.0):
                ax.annotate(f"{t_next:.0f}s", (p[1], p[2]), textcoords="offset points", xytext=(4, 4),
                            fontsize=6.5, color=colour)
                last = (p[1], p[2])
            t_next += TICK_S


def plot_trajectories(run: Any, path: Path, truth_shift: tuple[float, float], truth_offset_s: float) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Circle

    tr = _Tracks(run, truth_shift, truth_offset_s)
    instants = _instants(run, tr)
    fig = plt.figure(figsize=(11, 12))
    gs = fig.add_gridspec(2, max(len(instants), 1), height_ratios=[3.0, 1.0])
    ax = fig.add_subplot(gs[0, :])
    ax.plot([p[1] for p in tr.own], [p[2] for p in tr.own], "-", color=_OWN, lw=1.6, label="own ship", zorder=3)
    steer = [(p[1], p[2]) if p[3] in ("engaging", "avoid", "resuming") else (math.nan, math.nan) for p in tr.own_svc]
    ax.plot([p[0] for p in steer], [p[1] for p in steer], "-", color=_STEER, lw=7, alpha=0.25,
            solid_capstyle="round", label="own ship, steered by the service", zorder=2)
    _time_ticks(ax, tr.own, _OWN, label=True)
    for k in tr.keys:
        c, name = tr.colour[k], tr.names[k]
        if k in tr.truth:
            ax.plot([p[1] for p in tr.truth[k]], [p[2] for p in tr.truth[k]], "-", color=c, lw=1.2, label=name)
        if k in tr.svc:
            ax.plot([p[1] for p in tr.svc[k]], [p[2] for p in tr.svc[k]], "--", color=c, lw=0.9, alpha=0.8,
                    label=None if k in tr.truth else name)
        _time_ticks(ax, tr.target(k), c, label=False)
        # safety circle at the closest approach, with its range
        pts = tr.target(k)
        near = [(math.hypot(p[1] - o[1], p[2] - o[2]), p, o) for p in pts if (o := tr.at(tr.own, p[0]))]
        if near:
            d, p, o = min(near, key=lambda x: x[0])
            ax.add_patch(Circle((p[1], p[2]), tr.radius, fill=False, ls=":", color=c, lw=1.0))
            ax.plot([p[1], o[1]], [p[2], o[2]], ":", color=c, lw=0.8)
            ax.annotate(f"{d:.0f} m at {p[0]:.0f}s", (p[1], p[2]), textcoords="offset points", xytext=(6, -10),
                        fontsize=7, color=c)
    x0, x1, y0, y1 = tr.extent()
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_aspect("equal", adjustable="box")
    ax.set_xlabel("east of the service's origin (HOME, else its first fix) [m]")
    ax.set_ylabel("north of the service's origin [m]")
    ax.set_title(f"Encounter (ground truth solid, service's view dashed; dots every {TICK_S:.0f} s; circles: "
                 f"the service's safety radius {tr.radius:g} m at each closest approach)", fontsize=10)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8, loc="best")
    for i, (t, label) in enumerate(instants):
        _snapshot(fig.add_subplot(gs[1, i]), tr, t, label, Circle)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def _snapshot(ax, tr: _Tracks, t: float, label: str, Circle) -> None:
    o = tr.at(tr.own, t)
    if o is None:
        ax.set_axis_off()
        return
    near = [math.hypot(p[1] - o[1], p[2] - o[2]) for k in tr.keys if (p := tr.at(tr.target(k), t))]
    near = [d for d in near if d <= 2.0 * CROP_RANGE_M]
    half = min(max(3.0 * tr.radius, 250.0, 1.15 * max(near, default=0.0)), 2.0 * CROP_RANGE_M)
    for k in tr.keys:
        pts = tr.target(k)
        p = tr.at(pts, t)
        if p is None:
            continue
        c = tr.colour[k]
        trail = [q for q in pts if t - TRAIL_S <= q[0] <= t]
        ax.plot([q[1] for q in trail], [q[2] for q in trail], "-", color=c, lw=0.8, alpha=0.5)
        ax.add_patch(Circle((p[1], p[2]), tr.radius, fill=False, ls=":", color=c, lw=1.0))
        ax.plot(p[1], p[2], "o", color=c, ms=4)
        _arrow(ax, p[1], p[2], p[3], 0.35 * half, c)
    trail = [q for q in tr.own if t - TRAIL_S <= q[0] <= t]
    ax.plot([q[1] for q in trail], [q[2] for q in trail], "-", color=_OWN, lw=1.0, alpha=0.6)
    ax.plot(o[1], o[2], "s", color=_OWN, ms=4)
    _arrow(ax, o[1], o[2], o[3], 0.35 * half, _OWN)
    ax.set_xlim(o[1] - half, o[1] + half)
    ax.set_ylim(o[2] - half, o[2] + half)
    ax.set_aspect("equal")
    ax.set_title(f"t = {t:.0f} s ({label})", fontsize=9)
    ax.tick_params(labelsize=7)
    ax.grid(True, alpha=0.3)


def _signed(course_deg):
    """Compass degrees -> (-180, 180] so a course around north does not jump 0/360 (as the paper's -39 deg)."""
    if course_deg is None:
        return math.nan
    d = course_deg % 360.0
    return d - 360.0 if d > 180.0 else d


def _course(course_deg, sog_mps) -> float:
    """The course, or NaN (not drawn) while the boat is too slow for it to mean anything."""
    return _signed(course_deg) if sog_mps is not None and sog_mps >= MIN_SOG_FOR_COURSE_MPS else math.nan


def plot_course_speed(run: Any, path: Path, truth_offset_s: float) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    recs = run.decisions
    t = [r["t_s"] for r in recs]
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(10, 6.5), sharex=True)
    # commanded: what was sent to the autopilot (a step line, gaps when nothing was sent)
    cmd_t = [r["t_s"] for r in recs]
    cmd_c = [_signed(r["commanded"]["course_deg"]) if r.get("commanded") else math.nan for r in recs]
    cmd_v = [r["commanded"]["speed_mps"] if r.get("commanded") else math.nan for r in recs]
    a1.step(cmd_t, cmd_c, where="post", color="tab:orange", lw=2.2, label="commanded (sent to autopilot)")
    a2.step(cmd_t, cmd_v, where="post", color="tab:orange", lw=2.2, label="commanded (sent to autopilot)")
    a1.plot(t, [_course(r["decision"]["course_deg"], r["decision"]["speed_mps"]) for r in recs], "--",
            color="tab:blue", lw=0.9, label="decided (every cycle)")
    a2.plot(t, [r["decision"]["speed_mps"] for r in recs], "--", color="tab:blue", lw=0.9, label="decided (every cycle)")
    if run.truth:
        tt = [x["t_s"] + truth_offset_s for x in run.truth]
        a1.plot(tt, [_course(x["own"]["cog_deg"], x["own"]["sog_mps"]) for x in run.truth], "-", color="black",
                lw=1.0, label="actual COG (ground truth)")
        a2.plot(tt, [x["own"]["sog_mps"] for x in run.truth], "-", color="black", lw=1.0, label="actual SOG (ground truth)")
    a1.plot(t, [_course(r["own"]["course_deg"], r["own"]["speed_mps"]) for r in recs], ".", color="0.55", ms=2,
            label="actual, as the service saw it")
    a2.plot(t, [r["own"]["speed_mps"] for r in recs], ".", color="0.55", ms=2, label="actual, as the service saw it")
    spans, start = [], None
    for r in recs:                       # the service steering (GUIDED), shaded on both axes
        on = r["state"] in ("engaging", "avoid", "resuming")
        if on and start is None:
            start = r["t_s"]
        elif not on and start is not None:
            spans.append((start, r["t_s"]))
            start = None
    if start is not None:
        spans.append((start, recs[-1]["t_s"]))
    for i, (a, b) in enumerate(spans):
        for ax in (a1, a2):
            ax.axvspan(a, b, color="tab:red", alpha=0.07, lw=0, label="service steering" if i == 0 else None)
    a1.set_ylabel("course [deg, -180..180]")
    a2.set_ylabel("speed [m/s]")
    a2.set_xlabel("autopilot time [s]")
    for a in (a1, a2):
        a.grid(True, alpha=0.3)
        a.legend(fontsize=7, loc="best")
    a1.set_title(f"Course and speed (course not drawn below {MIN_SOG_FOR_COURSE_MPS} m/s over ground)", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path
