"""COLREGS classification checked against the rules, not against itself (issue 12).

``oracle`` below is written from the text of Rules 13-15 and 17 with the project's tolerances as
literal numbers (it does not read ``DecisionSettings``), and is checked, table-driven at both sides
of every sector edge and with hypothesis over the whole relative-bearing x course-difference plane,
against the three implementations: the numpy ``colregs.classify``, the compiled ``_setup_kernel.classify``
(what ``decide()`` runs) and the full geometric path ``build_problem`` (bearing and aspect computed
from positions).

Conventions: ``rb`` = relative bearing of the target from the own bow, clockwise, [0, 360);
``cd`` = target course minus own course, [0, 360).  The own ship's bearing from the target's bow
(the aspect) follows from them: ``asp = rb + 180 - cd``.
"""

from __future__ import annotations

import dataclasses
import importlib
import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from service.decision import DecisionSettings, OwnShip, Target, _kernels, _setup_kernel, build_problem
from service.decision import colregs as col
from service.decision.types import Encounter, Role, Side

D = importlib.import_module("service.decision.decide")
needs_numba = pytest.mark.skipif(not _kernels.HAVE_NUMBA, reason="numba kernel not available")

HO, GW, SO, OVT, OVN, NO = (Encounter.HEAD_ON, Encounter.CROSSING_GIVE_WAY, Encounter.CROSSING_STAND_ON,
                            Encounter.OVERTAKING, Encounter.BEING_OVERTAKEN, Encounter.NO_RISK)
NUW = Encounter.NOT_UNDER_WAY

# The rules' numbers (degrees).  Rule 13(b): "more than 22.5 degrees abaft her beam" -> 90 + 22.5.
ABAFT_BEAM_DEG = 112.5
# Rule 14 "ahead or nearly ahead ... reciprocal or nearly reciprocal courses": the project's tolerances
HEAD_ON_BEARING_DEG = 10.0
HEAD_ON_COURSE_DEG = 15.0
# Rule 17(a)(ii)/(b) gate of the project: DCPA < 60 m and 0 <= TCPA <= 60 s
EXTREMIS_DCPA_M = 60.0
EXTREMIS_TCPA_S = 60.0
# ... or, a vessel crossing from port, at any TCPA before her CPA within 150 m (Rule 17(b) "so close" in
# space: a vessel closing slowly is near long before the 60 s window; not one overtaking us)
EXTREMIS_RANGE_M = 150.0
# Rule 3(i) "under way" = not at anchor, made fast to the shore or aground; the project reads a target
# slower than 0.5 kn (0.25 m/s) as not under way
NOT_UNDER_WAY_MPS = 0.25


def oracle(rb_deg: float, cd_deg: float, *, risk: bool = True, dcpa_m: float = 500.0, tcpa_s: float = 200.0,
           speed_mps: float = 4.0, range_m: float = math.inf):
    """(encounter, role, side, turn) for the own ship, from the rules.

    side: Side.PORT = the target passes on the own port side (port to port / astern of a crossing
    vessel); turn: +1 = no alteration to port, 0 = free.
    """
    soon = dcpa_m < EXTREMIS_DCPA_M and 0.0 <= tcpa_s <= EXTREMIS_TCPA_S
    near = dcpa_m < EXTREMIS_DCPA_M and tcpa_s >= 0.0 and range_m <= EXTREMIS_RANGE_M
    if not risk:
        return NO, Role.NONE, Side.ANY, 0
    # Rules 13-17 are rules between vessels under way: one at anchor, aground or stopped has neither
    # a give-way nor a stand-on role towards us, whatever her heading; we keep clear of her, either side
    if speed_mps < NOT_UNDER_WAY_MPS:
        return NUW, Role.GIVE_WAY, Side.ANY, 0
    rb = rb_deg % 360.0
    asp = (rb_deg + 180.0 - cd_deg) % 360.0
    # Rule 13(b),(c): own ship comes up with the target from more than 22.5 deg abaft the target's
    # beam -> overtaking (in doubt: overtaking, so this is checked first), keep out of the way (13(a)).
    if ABAFT_BEAM_DEG < asp < 360.0 - ABAFT_BEAM_DEG:
        return OVT, Role.GIVE_WAY, Side.ANY, 0
    # Rule 13 seen from the other vessel: she comes up from more than 22.5 deg abaft our beam ->
    # we are being overtaken, stand on (Rule 17(a)(i)) ...
    if ABAFT_BEAM_DEG < rb < 360.0 - ABAFT_BEAM_DEG:
        role, turn = Role.STAND_ON, 0
        if soon:
            role = Role.IN_EXTREMIS        # ... until she alone cannot avoid collision (17(a)(ii), (b))
        return OVN, role, Side.ANY, turn
    # Rule 14: nearly ahead on nearly reciprocal courses: both alter to starboard, pass port to port
    ahead_off = min(rb, 360.0 - rb)
    if ahead_off <= HEAD_ON_BEARING_DEG and abs(cd_deg % 360.0 - 180.0) <= HEAD_ON_COURSE_DEG:
        return HO, Role.GIVE_WAY, Side.PORT, 1
    # Rule 15: the vessel which has the other on her own starboard side keeps out of the way and
    # avoids crossing ahead of her (passes astern: the target on our port side); Rule 16/17(c): no
    # alteration to port
    if rb <= ABAFT_BEAM_DEG:
        return GW, Role.GIVE_WAY, Side.PORT, 1
    # target on our port side: we stand on (Rule 17(a)(i)); in extremis we act, not to port (17(c))
    if soon or near:
        return SO, Role.IN_EXTREMIS, Side.ANY, 1
    return SO, Role.STAND_ON, Side.ANY, 0


def cd_for_aspect(rb_deg, asp_deg):
    return (rb_deg + 180.0 - asp_deg) % 360.0


e = 0.01   # both sides of an edge, degrees (far above rounding, far below anything a sensor resolves)
# (rb deg, cd deg, expected encounter)  -- role/side/turn follow from the oracle
TABLE = [
    # starboard crossing sector ends 22.5 deg abaft the starboard beam (the 100 deg case)
    (100.0, 270.0, GW),
    (ABAFT_BEAM_DEG - e, 270.0, GW), (ABAFT_BEAM_DEG + e, 270.0, OVN),
    (ABAFT_BEAM_DEG - e, 300.0, GW), (ABAFT_BEAM_DEG + e, 300.0, OVN),
    (90.0, 250.0, GW), (60.0, 270.0, GW), (1.0, 270.0, GW),
    # port sector edge, 22.5 deg abaft the port beam
    (360.0 - ABAFT_BEAM_DEG - e, 90.0, OVN), (360.0 - ABAFT_BEAM_DEG + e, 90.0, SO),
    (270.0, 90.0, SO), (300.0, 60.0, SO), (359.0, 90.0, SO),
    # dead astern, both sides of the stern: being overtaken
    (180.0, 0.0, OVN), (179.0, 2.0, OVN), (181.0, 358.0, OVN),
    # overtaking: own ship more than 22.5 deg abaft the target's beam (aspect edges)
    (20.0, cd_for_aspect(20.0, ABAFT_BEAM_DEG - e), GW), (20.0, cd_for_aspect(20.0, ABAFT_BEAM_DEG + e), OVT),
    (340.0, cd_for_aspect(340.0, 360.0 - ABAFT_BEAM_DEG + e), SO),
    (340.0, cd_for_aspect(340.0, 360.0 - ABAFT_BEAM_DEG - e), OVT),
    (0.0, 0.0, OVT), (10.0, 5.0, OVT), (350.0, 355.0, OVT), (45.0, 10.0, OVT), (300.0, 340.0, OVT),
    # both abaft each other's beam (sterns toward each other): in doubt, overtaking (Rule 13(c))
    (180.0, 180.0, OVT),
    # head-on: bearing tolerance, both bows
    (0.0, 180.0, HO), (HEAD_ON_BEARING_DEG - e, 180.0, HO), (HEAD_ON_BEARING_DEG + e, 180.0, GW),
    (360.0 - HEAD_ON_BEARING_DEG + e, 180.0, HO), (360.0 - HEAD_ON_BEARING_DEG - e, 180.0, SO),
    # head-on: course tolerance, both sides of the reciprocal
    (0.0, 180.0 - HEAD_ON_COURSE_DEG + e, HO), (0.0, 180.0 - HEAD_ON_COURSE_DEG - e, GW),
    (0.0, 180.0 + HEAD_ON_COURSE_DEG - e, HO), (0.0, 180.0 + HEAD_ON_COURSE_DEG + e, GW),
    (355.0, 180.0 + HEAD_ON_COURSE_DEG + e, SO), (355.0, 180.0 - HEAD_ON_COURSE_DEG - e, SO),
    (5.0, 170.0, HO), (355.0, 190.0, HO), (9.0, 166.0, HO), (351.0, 194.0, HO),
]


def _classify_numpy(s, rb, cd, c0=0.7, v0=5.0, risk=None, dcpa=None, tcpa=None, speed=4.0, rng=1e4):
    rb, cd = np.radians(np.asarray(rb, float)), np.radians(np.asarray(cd, float))
    n = rb.size
    asp = np.mod(rb + math.pi - cd, 2 * math.pi)
    tc = np.mod(c0 + cd, 2 * math.pi)
    risk = np.ones(n, bool) if risk is None else np.asarray(risk, bool)
    dcpa = np.full(n, 500.0) if dcpa is None else np.asarray(dcpa, float)
    tcpa = np.full(n, 200.0) if tcpa is None else np.asarray(tcpa, float)
    return col.classify(s, c0, v0, tc, np.broadcast_to(np.asarray(speed, float), (n,)).copy(), rb, asp, risk,
                        dcpa, tcpa, None, np.broadcast_to(np.asarray(rng, float), (n,)))


def _classify_kernel(s, rb, cd, c0=0.7, v0=5.0, risk=None, dcpa=None, tcpa=None, speed=4.0, rng=1e4):
    rb, cd = np.radians(np.asarray(rb, float)), np.radians(np.asarray(cd, float))
    n = rb.size
    M = np.zeros((len(D.ROWS), n))
    M[D.ROWS["range"]] = rng
    M[D.ROWS["rel_bearing"]] = rb
    M[D.ROWS["aspect"]] = np.mod(rb + math.pi - cd, 2 * math.pi)
    M[D.ROWS["dcpa"]] = 500.0 if dcpa is None else dcpa
    M[D.ROWS["tcpa"]] = 200.0 if tcpa is None else tcpa
    M[D.ROWS["risk"]] = 1.0 if risk is None else np.asarray(risk, float)
    A = np.zeros((n, 6))
    A[:, 2], A[:, 3] = np.mod(c0 + cd, 2 * math.pi), speed
    out = np.empty((4, n), dtype=np.int8)
    prm = np.array([float(s.profile == "paper"), s.abaft_beam_rad, s.head_on_bearing_tol_rad,
                    s.head_on_course_tol_rad, s.in_extremis_dcpa_m, s.in_extremis_tcpa_s, c0, v0,
                    s.in_extremis_range_m])
    _setup_kernel.classify(M, A, D._NO_HINT, prm, out)
    return out[0], out[1], out[2], out[3]


IMPLS = [pytest.param(_classify_numpy, id="numpy"),
         pytest.param(_classify_kernel, id="compiled", marks=needs_numba)]


def decoded(res, k):
    enc, role, side, turn = (int(r[k]) for r in res)
    return col.ENCOUNTERS[enc], col.ROLES[role], col.SIDES[side], turn


def test_default_settings_are_the_rules_numbers():
    s = DecisionSettings()
    assert math.degrees(s.abaft_beam_rad) == pytest.approx(ABAFT_BEAM_DEG, abs=1e-9)
    assert math.degrees(s.head_on_bearing_tol_rad) == pytest.approx(HEAD_ON_BEARING_DEG, abs=1e-9)
    assert math.degrees(s.head_on_course_tol_rad) == pytest.approx(HEAD_ON_COURSE_DEG, abs=1e-9)
    assert (s.in_extremis_dcpa_m, s.in_extremis_tcpa_s, s.in_extremis_range_m) == (
        EXTREMIS_DCPA_M, EXTREMIS_TCPA_S, EXTREMIS_RANGE_M)


def test_table_agrees_with_the_oracle():
    """The table is the rules' reading; the oracle is its generalisation: they must agree."""
    for rb, cd, enc in TABLE:
        assert oracle(rb, cd)[0] is enc, (rb, cd)


@pytest.mark.parametrize("impl", IMPLS)
@pytest.mark.parametrize("c0_deg", [0.0, 40.0, 183.0, 359.5])
def test_sector_edges_table(impl, c0_deg):
    s = DecisionSettings()
    rb = [r[0] for r in TABLE]
    cd = [r[1] for r in TABLE]
    res = impl(s, rb, cd, c0=math.radians(c0_deg))
    for k, (r, c, enc) in enumerate(TABLE):
        assert decoded(res, k) == oracle(r, c), (r, c, enc)


@pytest.mark.parametrize("impl", IMPLS)
def test_exactly_on_the_starboard_edge_is_still_crossing(impl):
    """Rule 13(b) says *more than* 22.5 deg abaft the beam: exactly on it is not overtaking."""
    s = DecisionSettings()
    res = impl(s, [math.degrees(s.abaft_beam_rad)], [270.0])
    assert decoded(res, 0)[0] is GW


@pytest.mark.parametrize("impl", IMPLS)
def test_risk_gate_and_in_extremis_edges(impl):
    """No risk: no role.  Stand-on vessels (port crossing, being overtaken) act in extremis at
    DCPA < 60 m with 0 <= TCPA <= 60 s (both ends of the TCPA gate included, DCPA strictly below);
    give-way vessels are give-way whatever the gate."""
    s = DecisionSettings()
    rows = []   # rb, cd, risk, dcpa, tcpa
    for rb, cd in ((270.0, 90.0), (180.0, 0.0), (45.0, 270.0), (0.0, 180.0), (20.0, 10.0)):
        for risk, dcpa, tcpa in ((False, 10.0, 30.0), (True, 10.0, 30.0), (True, 59.99, 30.0), (True, 60.0, 30.0),
                                 (True, 10.0, 0.0), (True, 10.0, -0.01), (True, 10.0, 60.0), (True, 10.0, 60.01)):
            rows.append((rb, cd, risk, dcpa, tcpa))
    cols = list(zip(*rows))
    res = impl(s, cols[0], cols[1], risk=cols[2], dcpa=np.array(cols[3]), tcpa=np.array(cols[4]))
    for k, (rb, cd, risk, dcpa, tcpa) in enumerate(rows):
        assert decoded(res, k) == oracle(rb, cd, risk=risk, dcpa_m=dcpa, tcpa_s=tcpa), rows[k]


@pytest.mark.parametrize("impl", IMPLS)
def test_in_extremis_range_gate(impl):
    """Rule 17(b) "so close": a stand-on vessel in a crossing acts once the vessel crossing from port is
    within 150 m, whatever the TCPA (before her CPA, DCPA below the gate: both ends of the range
    included); being overtaken, the TCPA window alone; give-way vessels stay give-way."""
    s = DecisionSettings()
    rows = []   # rb, cd, dcpa, tcpa, range
    for rb, cd in ((270.0, 20.0), (180.0, 0.0), (45.0, 270.0), (0.0, 180.0)):
        for dcpa, tcpa, rng in ((10.0, 200.0, 150.0), (10.0, 200.0, 150.01), (10.0, 200.0, 149.0),
                                (10.0, 200.0, 0.0), (60.0, 200.0, 100.0), (59.99, 200.0, 100.0),
                                (59.0, -0.01, 100.0), (59.0, 0.0, 100.0), (10.0, 200.0, 1e4), (10.0, 61.0, 150.01)):
            rows.append((rb, cd, dcpa, tcpa, rng))
    cols = [np.array(c) for c in zip(*rows)]
    res = impl(s, cols[0], cols[1], dcpa=cols[2], tcpa=cols[3], rng=cols[4])
    for k, (rb, cd, dcpa, tcpa, rng) in enumerate(rows):
        assert decoded(res, k) == oracle(rb, cd, dcpa_m=dcpa, tcpa_s=tcpa, range_m=rng), rows[k]
    # the gate can be switched off: the TCPA window alone
    off = impl(dataclasses.replace(s, in_extremis_range_m=0.0), [270.0, 270.0], [20.0, 20.0],
               dcpa=np.array([10.0, 10.0]), tcpa=np.array([200.0, 200.0]), rng=np.array([20.0, 0.0]))
    assert decoded(off, 0)[1] is Role.STAND_ON and decoded(off, 1)[1] is Role.STAND_ON   # off, even at 0 m
    tiny = impl(dataclasses.replace(s, in_extremis_range_m=0.5), [270.0], [20.0], dcpa=np.array([10.0]),
                tcpa=np.array([200.0]), rng=np.array([0.3]))
    assert decoded(tiny, 0)[1] is Role.IN_EXTREMIS                                       # any range > 0 is a gate


@pytest.mark.parametrize("impl", IMPLS)
def test_a_vessel_not_under_way_has_no_colregs_role(impl):
    """At anchor / stopped (both sides of 0.25 m/s), on every bearing and heading: not under way,
    give-way on either side (never stand-on - never "hold course towards her until in extremis"),
    even inside the in-extremis gate; just above the threshold the sector rules apply again."""
    s = DecisionSettings()
    rows = []   # rb, cd, speed, dcpa, tcpa
    for rb, cd in ((270.0, 90.0), (300.0, 60.0), (180.0, 0.0), (0.0, 180.0), (45.0, 270.0), (10.0, 5.0)):
        for speed in (0.0, NOT_UNDER_WAY_MPS - 1e-3, NOT_UNDER_WAY_MPS, NOT_UNDER_WAY_MPS + 1e-3, 1.0):
            for dcpa, tcpa in ((500.0, 200.0), (10.0, 30.0)):
                rows.append((rb, cd, speed, dcpa, tcpa))
    cols = list(zip(*rows))
    res = impl(s, cols[0], cols[1], dcpa=np.array(cols[3]), tcpa=np.array(cols[4]), speed=np.array(cols[2]))
    n_still = 0
    for k, (rb, cd, speed, dcpa, tcpa) in enumerate(rows):
        want = oracle(rb, cd, dcpa_m=dcpa, tcpa_s=tcpa, speed_mps=speed)
        assert decoded(res, k) == want, rows[k]
        n_still += want[0] is NUW
    assert n_still == 6 * 2 * 2


def test_an_anchored_vessel_dead_ahead_is_kept_clear_of_not_stood_on_for():
    """The full path (positions in): an anchored ship (SOG 0) fine on the port bow, lying across our
    course, would be "crossing from port" by her heading; she is not under way, and decide() keeps
    clear of her at once instead of standing on."""
    from service.decision import decide
    from service.decision.types import Action
    own = OwnShip(0.0, 0.0, 0.0, 5.0)
    anchored = Target("mmsi:257000001", 500.0, -10.0, math.radians(90.0), 0.0, 60.0, 12.0)
    p = build_problem(own, [anchored], DecisionSettings())
    assert col.ENCOUNTERS[p.enc[0]] is NUW and col.ROLES[p.role[0]] is Role.GIVE_WAY
    d = decide(own, [anchored], DecisionSettings())
    assert d.action is Action.AVOID
    assert d.assessments[0].encounter is NUW


_EDGES_RB = (ABAFT_BEAM_DEG, 360.0 - ABAFT_BEAM_DEG, HEAD_ON_BEARING_DEG, 360.0 - HEAD_ON_BEARING_DEG, 0.0, 360.0)
_EDGES_CD = (180.0 - HEAD_ON_COURSE_DEG, 180.0 + HEAD_ON_COURSE_DEG)


def _off_edges(rb, cd, margin=1e-6):
    asp = (rb + 180.0 - cd) % 360.0
    return (min(abs(rb - x) for x in _EDGES_RB) > margin and min(abs(cd - x) for x in _EDGES_CD) > margin
            and min(abs(asp - x) for x in (ABAFT_BEAM_DEG, 360.0 - ABAFT_BEAM_DEG)) > margin)


_deg = st.floats(0.0, 360.0, exclude_max=True, allow_nan=False)


@settings(max_examples=400, deadline=None)
@given(rb=_deg, cd=_deg, c0=_deg)
def test_whole_plane_numpy_matches_the_oracle(rb, cd, c0):
    assume(_off_edges(rb, cd))
    res = _classify_numpy(DecisionSettings(), [rb], [cd], c0=math.radians(c0))
    assert decoded(res, 0) == oracle(rb, cd)


@needs_numba
@settings(max_examples=400, deadline=None)
@given(rb=_deg, cd=_deg, c0=_deg)
def test_whole_plane_compiled_matches_the_oracle(rb, cd, c0):
    assume(_off_edges(rb, cd))
    res = _classify_kernel(DecisionSettings(), [rb], [cd], c0=math.radians(c0))
    assert decoded(res, 0) == oracle(rb, cd)


def test_dense_grid_over_the_plane_both_paths():
    """A 1-degree-offset grid (half-degree points, never on an edge) over the whole plane:
    129,600 situations, every one as the rules say, numpy and compiled."""
    g = np.arange(0.25, 360.0, 1.0)
    RB, CD = (a.ravel() for a in np.meshgrid(g, g + 0.5 - 0.25))
    want = [oracle(r, c) for r, c in zip(RB.tolist(), CD.tolist())]
    want_codes = np.array([[col.ENCOUNTERS.index(w[0]), col.ROLES.index(w[1]),
                            {Side.ANY: 0, Side.PORT: -1, Side.STARBOARD: 1}[w[2]], w[3]] for w in want]).T
    impls = [_classify_numpy] + ([_classify_kernel] if _kernels.HAVE_NUMBA else [])
    for impl in impls:
        res = np.array(impl(DecisionSettings(), RB, CD, c0=1.3))
        bad = np.flatnonzero((res != want_codes).any(axis=0))
        assert bad.size == 0, (impl.__name__, [(RB[i], CD[i]) for i in bad[:5]])


# -- the full geometric path: positions and courses in, classification out ------------------------

def _scene(rb_deg, cd_deg, own_course_deg, range_m=900.0, own_speed=5.0):
    """A target at relative bearing ``rb`` and course difference ``cd`` on a collision-ish course:
    the target's velocity is chosen so that it closes the own ship (risk), whatever the geometry."""
    c0 = math.radians(own_course_deg)
    b = c0 + math.radians(rb_deg)
    n, e_ = range_m * math.cos(b), range_m * math.sin(b)
    return OwnShip(0.0, 0.0, c0 % (2 * math.pi), own_speed), Target("t", n, e_, (c0 + math.radians(cd_deg)) % (2 * math.pi), 4.0)


GEOM = [(100.0, 270.0), (ABAFT_BEAM_DEG - 0.5, 300.0), (ABAFT_BEAM_DEG + 0.5, 300.0),
        (360.0 - ABAFT_BEAM_DEG + 0.5, 60.0), (360.0 - ABAFT_BEAM_DEG - 0.5, 60.0),
        (HEAD_ON_BEARING_DEG - 0.5, 180.0), (HEAD_ON_BEARING_DEG + 0.5, 180.0),
        (0.0, 180.0 - HEAD_ON_COURSE_DEG + 0.5), (0.0, 180.0 - HEAD_ON_COURSE_DEG - 0.5),
        (300.0, 90.0), (20.0, cd_for_aspect(20.0, ABAFT_BEAM_DEG + 0.5)),
        (20.0, cd_for_aspect(20.0, ABAFT_BEAM_DEG - 0.5))]


@pytest.mark.parametrize("own_course_deg", [0.0, 77.0, 270.0])
@pytest.mark.parametrize("rb,cd", GEOM)
@pytest.mark.parametrize("numba", [True, False])
def test_geometric_path_matches_the_oracle(rb, cd, own_course_deg, numba, monkeypatch, numpy_path):
    if numba and not _kernels.HAVE_NUMBA:
        pytest.skip("numba kernel not available")
    if not numba:
        numpy_path()
    own, tgt = _scene(rb, cd, own_course_deg)
    p = build_problem(own, [tgt], DecisionSettings(dcpa_threshold_m=2000.0, tcpa_threshold_s=1e4, horizon_s=1e4))
    assert p.risk[0]                               # every scene closes the own ship
    assert math.degrees(p.rel_bearing[0]) == pytest.approx(rb % 360.0, abs=1e-6)
    got = (col.ENCOUNTERS[p.enc[0]], col.ROLES[p.role[0]], col.SIDES[int(p.side[0])], int(p.turn[0]))
    assert got == oracle(rb, cd, dcpa_m=float(p.dcpa[0]), tcpa_s=float(p.tcpa[0]))


def test_geometric_scenes_are_all_risks():
    for rb, cd in GEOM:
        own, tgt = _scene(rb, cd, 0.0)
        p = build_problem(own, [tgt], DecisionSettings(dcpa_threshold_m=2000.0, tcpa_threshold_s=1e4, horizon_s=1e4))
        assert p.risk[0], (rb, cd)


# -- paper profile: Fig 5 sector edges on the course difference (own - target, anticlockwise) ------

def paper_oracle(diff_deg, faster):
    d = diff_deg % 360.0
    if d <= 45.0 or d >= 315.0:
        return (OVT, Side.STARBOARD, -1) if faster else (OVN, Side.ANY, 0)
    if 165.0 <= d <= 195.0:
        return HO, Side.PORT, 1
    if d < 165.0:
        return GW, Side.PORT, 1
    return SO, Side.STARBOARD, -1


@pytest.mark.parametrize("impl", IMPLS)
def test_paper_profile_sector_edges(impl):
    s = DecisionSettings(profile="paper")
    diffs = [0.0, 44.99, 45.01, 90.0, 164.99, 165.01, 180.0, 194.99, 195.01, 250.0, 314.99, 315.01]
    for v0, faster in ((5.0, True), (3.0, False)):   # targets at 4 m/s
        cd = [(-d) % 360.0 for d in diffs]           # paper difference = own - target course
        res = impl(s, [30.0] * len(diffs), cd, v0=v0)
        for k, d in enumerate(diffs):
            enc, role, side, turn = decoded(res, k)
            assert role is Role.GIVE_WAY
            assert (enc, side, turn) == paper_oracle(d, faster), (d, faster)


def test_classify_returns_int8_codes_and_accepts_0_1_risk():
    """The documented output: int8 code arrays (as the compiled kernel writes them); the risk gate
    may come as 0/1 numbers (e.g. a float matrix row)."""
    s = DecisionSettings()
    rb = np.radians([100.0, 270.0])
    cd = np.radians([270.0, 90.0])
    asp = np.mod(rb + math.pi - cd, 2 * math.pi)
    out = col.classify(s, 0.0, 5.0, cd, np.full(2, 4.0), rb, asp, np.array([1.0, 0.0]),
                       np.full(2, 500.0), np.full(2, 200.0))
    assert all(a.dtype == np.int8 for a in out)
    assert [col.ENCOUNTERS[e] for e in out[0]] == [GW, NO]
    assert [col.ROLES[r] for r in out[1]] == [Role.GIVE_WAY, Role.NONE]


def test_classify_names_a_bad_profile():
    s = DecisionSettings(profile="navy")
    with pytest.raises(ValueError, match="settings.profile must be 'colregs' or 'paper', got 'navy'"):
        col.classify(s, 0.0, 5.0, np.zeros(1), np.zeros(1), np.zeros(1), np.zeros(1), np.ones(1, bool),
                     np.zeros(1), np.zeros(1))
