"""Scenario sources of a campaign, all written as the plant's scenario TOML (``sim.scenario``).

Every case becomes a file ``<out>/scenarios/<case>.toml`` that replays on its own with
``make demo DEMO_ARGS="--scenario FILE"``.

* ``config/scenarios`` (or any folder / file): the canonical set, copied as they are.
* ``random:N`` (seed ``--seed``): :func:`random_scenario`, seeded per case (case ``i`` of seed ``s``
  draws from ``numpy.random.default_rng([s, i])``, so a case does not depend on how many are drawn).
  Kinds: head-on, crossing from starboard / port, overtaking, being overtaken, near-parallel
  converging (course difference 5-20 deg, ending abeam) and mixed (2-5 threats).  Every threat is
  placed from its CPA: time to CPA ``U(90, 220) s`` (mixed: spread over 70-260 s), DCPA
  ``U(0, 0.8 R)``, speed ratio per kind; a single-threat case gets 0-2 vessels passing clear.  Hulls:
  small craft (5-15 m, mostly AIS class B) and ships (30-120 m: long, narrow - the ellipse model).
  A third of the crossing / head-on threats manoeuvre mid-encounter: give way by themselves (the
  plant's ``colregs`` behaviour), turn the wrong way (20-40 deg to port) or stop.
* ``trafficgen`` (or ``trafficgen:DIR``): DNV's trafficgen baseline situations (maritime-schema
  JSON), converted by :func:`trafficgen_scenario` (scaling below).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterable

import numpy as np

from campaign.score import classify
from protocols.geo import LocalFrame

ROOT = Path(__file__).resolve().parent.parent
SCENARIO_DIR = ROOT / "config" / "scenarios"
TRAFFICGEN_DIR = ROOT / "config" / "trafficgen" / "baseline"     # DNV's 55 baseline situations (MIT), bundled

OWN_SPEED_MPS = 5.0
RADIUS_M = 50.0
#: a generated run lasts this many times the planned mission time: a mission that is completed late is
#: completed (its detour shows in the path ratio), and "never handed back" means it, not "out of time"
#: (with 1.25 x, runs in GUIDED at the end were mostly still on a long return leg)
TIME_SLACK = 2.0
KINDS = ("head_on", "crossing_give_way", "crossing_stand_on", "overtaking", "being_overtaken",
         "converging", "mixed")
SINGLE_KINDS = KINDS[:-1]


@dataclass(frozen=True)
class Case:
    case_id: str
    source: str          # "canonical" | "random" | "trafficgen"
    data: dict | None    # the scenario mapping (None: copy ``path``)
    path: Path | None = None
    kind: str = ""


# ------------------------------------------------------------------------------------- TOML out
def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if not math.isfinite(v):
            raise ValueError("scenario values must be finite")
        return repr(round(v, 6))
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{k} = {_toml_value(x)}" for k, x in v.items()) + " }"
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise TypeError(f"cannot write {type(v).__name__} to TOML")


def to_toml(data: dict, header: str = "") -> str:
    """A scenario mapping as TOML: ``[section]`` tables and ``[[targets]]`` (inline tables inside)."""
    out = [f"# {ln}" for ln in header.splitlines()] if header else []
    for key, val in data.items():
        if isinstance(val, dict):
            out.append(f"\n[{key}]")
            out += [f"{k} = {_toml_value(x)}" for k, x in val.items() if x is not None]
        elif isinstance(val, list) and val and all(isinstance(x, dict) for x in val):
            for item in val:
                out.append(f"\n[[{key}]]")
                out += [f"{k} = {_toml_value(x)}" for k, x in item.items() if x is not None]
    return "\n".join(out).lstrip("\n") + "\n"


# ------------------------------------------------------------------------------------- random
def _hull(rng: np.random.Generator) -> dict:
    if rng.random() < 0.5:
        length = float(rng.uniform(5.0, 15.0))
        return {"length_m": round(length, 1), "beam_m": round(length / 3.0, 1),
                "ais_class": "B" if rng.random() < 0.8 else "A", "ship_type": 37}
    length = float(rng.uniform(30.0, 120.0))
    return {"length_m": round(length, 1), "beam_m": round(length / 6.0, 1),
            "ais_class": "A" if rng.random() < 0.9 else "B", "ship_type": 70}


_KIND_DRAW = {   # (course offset from own deg (lo, hi), speed ratio (lo, hi))
    "head_on": ((172.0, 188.0), (0.6, 1.4)),
    "crossing_give_way": ((0.0, 360.0), (0.5, 1.5)),
    "crossing_stand_on": ((0.0, 360.0), (0.5, 1.5)),
    "overtaking": ((-20.0, 20.0), (0.25, 0.65)),
    "being_overtaken": ((-20.0, 20.0), (1.35, 2.0)),
    "converging": ((5.0, 20.0), (0.95, 1.12)),
}


def _place(rng, kind: str, own_course: float, tcpa_s: float, dcpa_m: float):
    """(north, east, course_rad, speed) of a target at t = 0 whose CPA with the own ship (constant
    velocities) is ``dcpa_m`` at ``tcpa_s``, of class ``kind`` at t = 0, within 300-1900 m; or None."""
    (clo, chi), (slo, shi) = _KIND_DRAW[kind]
    off = float(rng.uniform(clo, chi))
    if kind == "converging" and rng.random() < 0.5:
        off = -off
    course = (own_course + math.radians(off)) % (2 * math.pi)
    speed = OWN_SPEED_MPS * float(rng.uniform(slo, shi))
    vo = np.array([math.cos(own_course), math.sin(own_course)]) * OWN_SPEED_MPS
    vt = np.array([math.cos(course), math.sin(course)]) * speed
    vr = vt - vo
    if np.hypot(*vr) < 0.3:
        return None
    perp = np.array([-vr[1], vr[0]]) / np.hypot(*vr) * (dcpa_m if rng.random() < 0.5 else -dcpa_m)
    p_cpa_rel = perp                               # target minus own at the CPA
    p0 = p_cpa_rel - vr * tcpa_s                   # target minus own at t = 0 (own starts at 0, 0)
    rng0 = float(np.hypot(*p0))
    if not 300.0 <= rng0 <= 1900.0:
        return None
    if kind != "converging":
        cls = classify(own_course, OWN_SPEED_MPS, math.atan2(p0[1], p0[0]), course, speed)
        if cls != kind:
            return None
    return float(p0[0]), float(p0[1]), course, speed


def _target(rng, kind: str, own_course: float, tcpa_s: float, k: int, mmsi: int,
            clear: bool = False) -> dict | None:
    for _ in range(400):
        dcpa = float(rng.uniform(4.0, 8.0) * RADIUS_M) if clear else float(rng.uniform(0.0, 0.8) * RADIUS_M)
        placed = _place(rng, kind, own_course, tcpa_s, dcpa)
        if placed is not None:
            break
    else:
        return None
    n, e, course, speed = placed
    t = {"name": f"{kind[:10].upper()} {k}", "mmsi": mmsi, "north_m": round(n, 1), "east_m": round(e, 1),
         "course_deg": round(math.degrees(course) % 360.0, 2), "speed_mps": round(speed, 2), **_hull(rng)}
    if not clear and kind in ("head_on", "crossing_give_way", "crossing_stand_on") and rng.random() < 1 / 3:
        how = rng.choice(["colregs", "wrong_way", "stop"])
        if how == "colregs":
            t["behaviour"] = "colregs"
        elif how == "wrong_way":
            t["manoeuvres"] = [{"at_s": round(float(rng.uniform(0.3, 0.6) * tcpa_s), 1),
                                "course_change_deg": -round(float(rng.uniform(20.0, 40.0)), 1)}]
        else:
            t["manoeuvres"] = [{"at_s": round(float(rng.uniform(0.3, 0.6) * tcpa_s), 1), "speed_mps": 0.0}]
        t["name"] = t["name"][:14] + f" {how[:4].upper()}"
    return t


def random_scenario(seed: int, index: int, kind: str | None = None) -> tuple[str, dict]:
    """Case ``index`` of ``seed``: (kind, scenario mapping).  Deterministic in (seed, index)."""
    rng = np.random.default_rng([int(seed), int(index)])
    kind = kind or str(rng.choice(KINDS))
    own_course = float(rng.uniform(0.0, 2 * math.pi))
    targets: list[dict] = []
    mmsi0 = 338000000 + (int(seed) % 1000) * 1000 + 10 * (int(index) % 100)
    if kind == "mixed":
        n = int(rng.integers(2, 6))
        times = np.sort(rng.uniform(70.0, 260.0, n))
        latest = float(times[-1])
        for k in range(n):
            t = _target(rng, str(rng.choice(SINGLE_KINDS)), own_course, float(times[k]), k + 1, mmsi0 + k + 1)
            if t is not None:
                targets.append(t)
    else:
        t = None
        while t is None:                  # a draw that cannot be placed is drawn again
            tcpa = float(rng.uniform(150.0, 300.0) if kind == "converging" else rng.uniform(90.0, 220.0))
            t = _target(rng, kind, own_course, tcpa, 1, mmsi0 + 1)
        latest = tcpa
        targets.append(t)
        for k in range(int(rng.integers(0, 3))):
            c = _target(rng, str(rng.choice(SINGLE_KINDS[:5])), own_course, float(rng.uniform(60.0, 240.0)),
                        k + 2, mmsi0 + k + 2, clear=True)
            if c is not None:
                c["name"] = f"CLEAR {k + 2}"
                targets.append(c)
    leg_m = OWN_SPEED_MPS * (latest + 120.0)       # the mission goes on 2 min past the last CPA
    duration = round(leg_m / OWN_SPEED_MPS * TIME_SLACK, 1)
    wp = (leg_m * math.cos(own_course), leg_m * math.sin(own_course))
    data = {
        "scenario": {"name": f"random-{seed}-{index:04d}", "description": f"random {kind} (seed {seed}, case {index})",
                     "duration_s": duration, "safety_radius_m": RADIUS_M,
                     "origin_lat_deg": 59.9, "origin_lon_deg": 10.7},
        "own_ship": {"north_m": 0.0, "east_m": 0.0, "course_deg": round(math.degrees(own_course), 3),
                     "speed_mps": OWN_SPEED_MPS, "cruise_speed_mps": OWN_SPEED_MPS, "armed": True, "mode": "AUTO",
                     "waypoints": [{"north_m": round(wp[0], 1), "east_m": round(wp[1], 1)}]},
        "targets": targets,
    }
    return kind, data


# ------------------------------------------------------------------------------------- trafficgen
TG_SCALE = 0.2            # positions and hull sizes
_SHIP_TYPES = {"passenger": 60, "cargo": 70, "tanker": 80, "fishing": 30, "sailing": 36, "pleasure": 37,
               "tug": 52, "high speed craft": 40, "hsc": 40}


def trafficgen_scenario(path: str | Path, *, radius_m: float = RADIUS_M) -> dict:
    """One trafficgen situation (maritime-schema 0.2 JSON: lat/lon waypoints, SOG in knots, dimensions)
    as a scenario mapping, scaled to our boat: positions (about the own ship's start) and hull sizes
    x ``TG_SCALE`` (0.2: the 122 m own ship's situations shrink to ~1-2 km), every speed x (5 m/s / the
    own ship's SOG) so the own ship sails at our 5 m/s and the speed ratios stay; times to CPA shrink
    by 0.2 x (own SOG / 5 m/s), i.e. from ~10-20 min to ~2-4 min."""
    d = json.loads(Path(path).read_text(encoding="utf-8"))
    own = d["ownShip"]
    wps = own["waypoints"]
    lat0, lon0 = float(wps[0]["position"]["lat"]), float(wps[0]["position"]["lon"])
    frame = LocalFrame(lat0, lon0)

    def ned(pos: dict) -> tuple[float, float]:
        n, e = frame.to_ned(float(pos["lat"]), float(pos["lon"]))
        return n * TG_SCALE, e * TG_SCALE

    own_sog = float(wps[0].get("leg", {}).get("sog") or own.get("initial", {}).get("sog") or 10.0) * 0.514444
    kv = OWN_SPEED_MPS / own_sog
    own_pts = [ned(w["position"]) for w in wps]
    course0 = math.degrees(math.atan2(own_pts[1][1] - own_pts[0][1], own_pts[1][0] - own_pts[0][0])) % 360.0
    targets = []
    for k, ts in enumerate(d.get("targetShips", [])):
        twps = ts["waypoints"]
        p0 = ned(twps[0]["position"])
        if len(twps) > 1:
            p1 = ned(twps[1]["position"])
            course = math.degrees(math.atan2(p1[1] - p0[1], p1[0] - p0[0])) % 360.0
        else:
            course = float(ts.get("initial", {}).get("cog", ts.get("initial", {}).get("heading", 0.0)))
        sog_kn = float(twps[0].get("leg", {}).get("sog") or ts.get("initial", {}).get("sog") or 0.0)
        st = ts.get("static", {})
        dims = st.get("dimensions", {})
        length = max(5.0, float(dims.get("length", 50.0)) * TG_SCALE)
        beam = max(2.0, float(dims.get("width", 10.0)) * TG_SCALE)
        mmsi = int(st.get("mmsi") or 0)
        if not 100000000 <= mmsi <= 999999999:
            mmsi = 257900000 + 10 * k + 1
        stype = _SHIP_TYPES.get(str(st.get("shipType", "")).lower(), 70)
        targets.append({"name": str(st.get("name") or f"TARGET {k + 1}")[:20].upper(), "mmsi": mmsi,
                        "north_m": round(p0[0], 1), "east_m": round(p0[1], 1), "course_deg": round(course, 2),
                        "speed_mps": round(min(50.0, sog_kn * 0.514444 * kv), 2), "length_m": round(length, 1),
                        "beam_m": round(min(beam, length), 1), "ais_class": "A", "ship_type": stype})
    leg = sum(math.dist(a, b) for a, b in zip(own_pts, own_pts[1:]))
    own_mmsi = int(own.get("static", {}).get("mmsi") or 257000000)
    if own_mmsi in {t["mmsi"] for t in targets} or not 100000000 <= own_mmsi <= 999999999:
        own_mmsi = 257000000
    name = Path(path).stem
    return {
        "scenario": {"name": f"trafficgen-{name}", "description": str(d.get("title", ""))[:200],
                     "duration_s": round(leg / OWN_SPEED_MPS * TIME_SLACK, 1), "safety_radius_m": radius_m,
                     "origin_lat_deg": lat0, "origin_lon_deg": lon0},
        "own_ship": {"mmsi": own_mmsi, "north_m": 0.0, "east_m": 0.0, "course_deg": round(course0, 3),
                     "speed_mps": OWN_SPEED_MPS, "cruise_speed_mps": OWN_SPEED_MPS, "armed": True, "mode": "AUTO",
                     "waypoints": [{"north_m": round(n, 1), "east_m": round(e, 1)} for n, e in own_pts[1:]]},
        "targets": targets,
    }


# ------------------------------------------------------------------------------------- resolve
def resolve(spec: str, *, seed: int = 0) -> list[Case]:
    """``random:N`` | ``trafficgen[:DIR]`` | a folder of scenario TOMLs | one TOML file."""
    if spec.startswith("random:"):
        n = int(spec.split(":", 1)[1])
        out = []
        for i in range(n):
            kind, data = random_scenario(seed, i)
            out.append(Case(data["scenario"]["name"], "random", data, kind=kind))
        return out
    if spec == "trafficgen" or spec.startswith("trafficgen:"):
        d = Path(spec.split(":", 1)[1]) if ":" in spec else TRAFFICGEN_DIR
        if not d.is_dir():
            raise FileNotFoundError(f"trafficgen situations not found in {d}")
        out = []
        for p in sorted(d.glob("*.json")):
            data = trafficgen_scenario(p)
            n = len(data["targets"])
            out.append(Case(data["scenario"]["name"], "trafficgen", data, kind=f"{n}_ts"))
        return out
    p = Path(spec)
    if not p.exists() and (ROOT / spec).exists():
        p = ROOT / spec
    files: Iterable[Path] = sorted(p.glob("*.toml")) if p.is_dir() else [p]
    out = []
    for f in files:
        if not f.is_file():
            raise FileNotFoundError(f"no scenario file {f}")
        out.append(Case(f.stem, "canonical", None, path=f, kind=f.stem))
    return out


__all__ = ["Case", "KINDS", "random_scenario", "trafficgen_scenario", "resolve", "to_toml"]
