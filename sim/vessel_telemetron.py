"""Telemetron: the default own-ship hull of the plant (a documented proxy for the Lanxin USV).

The paper (Fan et al. 2021, Sec 6.2) simulates the Lanxin USV of Dalian Maritime University, whose
parameters are not published.  As a proxy we use NTNU / Maritime Robotics' *Telemetron*, an 8.45 m
high-speed RIB that NTNU has used for years as a COLAV test vessel, in the 3-DOF form of Eq 25.

Where each number comes from:

===========================  =========================  =============================================
quantity                      value                      source
===========================  =========================  =============================================
length, beam                  8.45 m, 2.71 m             Maritime Robotics Telemetron data (length as
                                                         in Eriksen & Breivik 2017; beam **assumed**)
M (m11, m22, m33)             3980 kg, 3980 kg,          Telemetron model of NTNU's colav-simulator /
                              19703 kg m^2               PSB-MPC (Tengesdal et al.; I. Hagen's sb_mpc
                                                         ``ship_model.cpp``), rigid-body M_RB only
D_l (d11, d22, d33)           50, 200, 1281              same source, linear damping
D_q (d11q, d22q, d33q)        135, 2000, 0               same source, quadratic damping
tau_u (Fx) range              [-6550, 13100] N           same source, thrust limits
yaw rate limit                15 deg/s                   same source (r_max)
speed limit                   10 m/s                     same source (U_max); emerges from damping:
                                                         50 u + 135 u^2 = 13100 N -> u_max = 9.67 m/s
yaw moment limit              8000 N m                   **assumed**: l_r * Fy with l_r = 4 m (the
                                                         thruster-to-CG lever arm of the sb_mpc model)
                                                         and an assumed lateral thrust of 2000 N
thrust slew                   13100 N/s                  **assumed** (0 -> full thrust in 1 s)
yaw moment slew               16000 N m/s                **assumed** (0 -> full moment in 0.5 s)
===========================  =========================  =============================================

With ``m11 == m22`` the Munk term ``(m11 - m22) u v`` of Eq 25 vanishes.  The turn-rate envelope is
also enforced by the controller (yaw-rate reference saturated at 15 deg/s).
"""

from __future__ import annotations

import math

from sim.dynamics import VesselParams

TELEMETRON = VesselParams(
    name="Telemetron",
    length_m=8.45,
    beam_m=2.71,
    m11_kg=3980.0,
    m22_kg=3980.0,
    m33_kgm2=19703.0,
    d11_ns_per_m=50.0,
    d22_ns_per_m=200.0,
    d33_nms=1281.0,
    d11q_ns2_per_m2=135.0,
    d22q_ns2_per_m2=2000.0,
    d33q_nms2=0.0,
    tau_u_min_n=-6550.0,
    tau_u_max_n=13100.0,
    tau_r_max_nm=8000.0,
    tau_u_slew_n_per_s=13100.0,
    tau_r_slew_nm_per_s=16000.0,
    yaw_rate_max_rps=math.radians(15.0),
    speed_max_mps=10.0,
)


def telemetron(**overrides: float) -> VesselParams:
    """The Telemetron parameters, optionally with fields overridden (e.g. ``length_m=10``)."""
    if not overrides:
        return TELEMETRON
    from dataclasses import replace

    return replace(TELEMETRON, **overrides)
