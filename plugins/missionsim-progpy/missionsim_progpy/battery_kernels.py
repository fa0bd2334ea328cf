"""BatteryCircuit's equations (``progpy.models.BatteryCircuit``, Daigle and Sankararaman 2013)
transcribed to numba, for speed.

The plain reference is ProgPy itself: :class:`missionsim_progpy.ProgPyModel` runs these only for
``BatteryCircuit`` proper (not a subclass) with ProgPy's default Euler step, and the plugin's
tests check them equal to ProgPy's ``next_state`` (+ ``apply_limits``), ``output``,
``event_state`` and ``threshold_met`` to 1e-12 relative.  The expressions follow ProgPy's
``dx``, ``output`` and ``event_state`` term for term; ``next_state`` is ProgPy's default,
x + dx dt.

States (in this order): tb (K), qb, qcp, qcs (C); input i (A); outputs t (K), v (V); event EOD.
The parameters come in one float64 array in the order of :data:`PARAMETERS`.
"""

from __future__ import annotations

import math

import numba
import numpy as np

#: the BatteryCircuit parameters the equations use, in the order of the parameter array
PARAMETERS = ("V0", "Rp", "qMax", "CMax", "VEOD", "VDropoff", "Cb0", "Cbp0", "Cbp1", "Cbp2",
              "Cbp3", "Rs", "Cs", "Rcp0", "Rcp1", "Rcp2", "Ccp", "Ta", "Jt", "ha", "hcp", "hcs")

_RP, _QMAX, _CMAX, _VEOD, _VDROP = 1, 2, 3, 4, 5
_CBP0, _CBP1, _CBP2, _CBP3 = 7, 8, 9, 10
_RS, _CS, _RCP0, _RCP1, _RCP2, _CCP = 11, 12, 13, 14, 15, 16
_TA, _JT, _HA, _HCP, _HCS = 17, 18, 19, 20, 21


def parameter_array(parameters) -> np.ndarray:
    """The float64 array of a ProgPy model's parameters, in the order of :data:`PARAMETERS`."""
    return np.array([float(parameters[k]) for k in PARAMETERS], dtype=np.float64)


@numba.njit(cache=True, inline="always")
def _voltage(p, qb, qcp, qcs):  # pragma: no cover - compiled
    """Terminal voltage Vb - Vcp - Vcs and the state of charge."""
    vcs = qcs / p[_CS]
    vcp = qcp / p[_CCP]
    soc = (p[_CMAX] - p[_QMAX] + qb) / p[_CMAX]
    cb = p[_CBP0] * soc ** 3 + p[_CBP1] * soc ** 2 + p[_CBP2] * soc + p[_CBP3]
    vb = qb / cb
    return vb - vcp - vcs, soc


@numba.njit(cache=True)
def next_state(p, x, i, dt, limit, out):  # pragma: no cover - compiled
    """ProgPy's Euler step x + dx(x, i) dt of every row of ``x`` (M, 4) under current ``i``
    (M,), then (``limit``) its state limits tb >= 0, qb >= 0, into ``out`` (M, 4)."""
    rs = p[_RS]
    for k in range(x.shape[0]):
        tb, qb, qcp, qcs = x[k, 0], x[k, 1], x[k, 2], x[k, 3]
        vcs = qcs / p[_CS]
        vcp = qcp / p[_CCP]
        soc = (p[_CMAX] - p[_QMAX] + qb) / p[_CMAX]
        cb = p[_CBP0] * soc ** 3 + p[_CBP1] * soc ** 2 + p[_CBP2] * soc + p[_CBP3]
        rcp = p[_RCP0] + p[_RCP1] * math.exp(p[_RCP2] * (-soc + 1))
        vb = qb / cb
        tbdot = (rcp * rs * p[_HA] * (p[_TA] - tb) + rcp * vcs ** 2 * p[_HCS]
                 + rs * vcp ** 2 * p[_HCP]) / (p[_JT] * rcp * rs)
        vp = vb - vcp - vcs
        ip = vp / p[_RP]
        ib = i[k] + ip
        icp = ib - vcp / rcp
        ics = ib - vcs / rs
        out[k, 0] = tb + tbdot * dt
        out[k, 1] = qb + -ib * dt
        if limit:
            out[k, 0] = max(out[k, 0], 0.0)
            out[k, 1] = max(out[k, 1], 0.0)
        out[k, 2] = qcp + icp * dt
        out[k, 3] = qcs + ics * dt


@numba.njit(cache=True)
def output(p, x, out):  # pragma: no cover - compiled
    """Outputs t (K) and v (V) of every row of ``x`` (M, 4) into ``out`` (M, 2)."""
    for k in range(x.shape[0]):
        v, _ = _voltage(p, x[k, 1], x[k, 2], x[k, 3])
        out[k, 0] = x[k, 0]
        out[k, 1] = v


@numba.njit(cache=True)
def event_state(p, x, out):  # pragma: no cover - compiled
    """EOD's event state min(SOC, (v - VEOD) / VDropoff) of every row into ``out`` (M,)."""
    for k in range(x.shape[0]):
        v, soc = _voltage(p, x[k, 1], x[k, 2], x[k, 3])
        out[k] = min(soc, (v - p[_VEOD]) / p[_VDROP])


@numba.njit(cache=True)
def threshold_met(p, x, out):  # pragma: no cover - compiled
    """EOD's threshold v < VEOD of every row into ``out`` (M,) (booleans)."""
    for k in range(x.shape[0]):
        v, _ = _voltage(p, x[k, 1], x[k, 2], x[k, 3])
        out[k] = v < p[_VEOD]


@numba.njit(cache=True)
def state_jacobian(p, x, i, dt, out):  # pragma: no cover - compiled
    """d next_state / dx of every row (M, 4, 4) into ``out``: I + dt d(dx)/dx, by hand from
    ProgPy's dx; a row held at a state limit (tb or qb at 0) is 0 there."""
    rs = p[_RS]
    cs, ccp, cmax, rp = p[_CS], p[_CCP], p[_CMAX], p[_RP]
    for k in range(x.shape[0]):
        tb, qb, qcp, qcs = x[k, 0], x[k, 1], x[k, 2], x[k, 3]
        vcs = qcs / cs
        vcp = qcp / ccp
        soc = (cmax - p[_QMAX] + qb) / cmax
        cb = p[_CBP0] * soc ** 3 + p[_CBP1] * soc ** 2 + p[_CBP2] * soc + p[_CBP3]
        dcb = (3.0 * p[_CBP0] * soc ** 2 + 2.0 * p[_CBP1] * soc + p[_CBP2]) / cmax
        grow = p[_RCP1] * math.exp(p[_RCP2] * (-soc + 1))
        rcp = p[_RCP0] + grow
        drcp = -p[_RCP2] * grow / cmax
        vb = qb / cb
        dvb = 1.0 / cb - qb * dcb / (cb * cb)
        jt = p[_JT]
        # dTb/dt = ha (Ta - tb) / Jt + vcs^2 hcs / (Jt Rs) + vcp^2 hcp / (Jt Rcp)
        t_tb = -p[_HA] / jt
        t_qb = -vcp * vcp * p[_HCP] * drcp / (jt * rcp * rcp)
        t_qcp = 2.0 * vcp * p[_HCP] / (jt * rcp * ccp)
        t_qcs = 2.0 * vcs * p[_HCS] / (jt * rs * cs)
        # ib = i + (vb - vcp - vcs) / Rp
        b_qb = dvb / rp
        b_qcp = -1.0 / (ccp * rp)
        b_qcs = -1.0 / (cs * rp)
        rows = ((t_tb, t_qb, t_qcp, t_qcs),
                (0.0, -b_qb, -b_qcp, -b_qcs),
                (0.0, b_qb + vcp * drcp / (rcp * rcp), b_qcp - 1.0 / (ccp * rcp), b_qcs),
                (0.0, b_qb, b_qcp, b_qcs - 1.0 / (cs * rs)))
        for r in range(4):
            for c in range(4):
                out[k, r, c] = (1.0 if r == c else 0.0) + dt * rows[r][c]
        ib = i[k] + (vb - vcp - vcs) / rp
        tbdot = (rcp * rs * p[_HA] * (p[_TA] - tb) + rcp * vcs ** 2 * p[_HCS]
                 + rs * vcp ** 2 * p[_HCP]) / (jt * rcp * rs)
        if tb + tbdot * dt < 0.0:
            out[k, 0, :] = 0.0
        if qb + -ib * dt < 0.0:
            out[k, 1, :] = 0.0


@numba.njit(cache=True)
def output_jacobian(p, x, out):  # pragma: no cover - compiled
    """d (t, v) / dx of every row (M, 2, 4) into ``out``."""
    cmax = p[_CMAX]
    for k in range(x.shape[0]):
        qb = x[k, 1]
        soc = (cmax - p[_QMAX] + qb) / cmax
        cb = p[_CBP0] * soc ** 3 + p[_CBP1] * soc ** 2 + p[_CBP2] * soc + p[_CBP3]
        dcb = (3.0 * p[_CBP0] * soc ** 2 + 2.0 * p[_CBP1] * soc + p[_CBP2]) / cmax
        out[k, 0, 0] = 1.0
        out[k, 0, 1] = 0.0
        out[k, 0, 2] = 0.0
        out[k, 0, 3] = 0.0
        out[k, 1, 0] = 0.0
        out[k, 1, 1] = 1.0 / cb - qb * dcb / (cb * cb)
        out[k, 1, 2] = -1.0 / p[_CCP]
        out[k, 1, 3] = -1.0 / p[_CS]


@numba.njit(cache=True)
def health_gradient(p, x, out):  # pragma: no cover - compiled
    """d (1 - clip(EOD's event state, 0, 1)) / dx of every row (M, 4) into ``out``: the
    state of charge's or the voltage's, whichever is the event state; 0 where it is clipped."""
    cmax = p[_CMAX]
    for k in range(x.shape[0]):
        qb = x[k, 1]
        v, soc = _voltage(p, qb, x[k, 2], x[k, 3])
        volt = (v - p[_VEOD]) / p[_VDROP]
        es = min(soc, volt)
        out[k, 0] = 0.0
        out[k, 1] = 0.0
        out[k, 2] = 0.0
        out[k, 3] = 0.0
        if es <= 0.0 or es >= 1.0:
            continue
        if soc <= volt:
            out[k, 1] = -1.0 / cmax
        else:
            cb = p[_CBP0] * soc ** 3 + p[_CBP1] * soc ** 2 + p[_CBP2] * soc + p[_CBP3]
            dcb = (3.0 * p[_CBP0] * soc ** 2 + 2.0 * p[_CBP1] * soc + p[_CBP2]) / cmax
            out[k, 1] = -(1.0 / cb - qb * dcb / (cb * cb)) / p[_VDROP]
            out[k, 2] = 1.0 / (p[_CCP] * p[_VDROP])
            out[k, 3] = 1.0 / (p[_CS] * p[_VDROP])
