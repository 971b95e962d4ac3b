"""The traction-system plant: parameter packing, closed-loop simulation and open-loop replay.

The compiled kernel lives in :mod:`._kernel`; this module turns a
:class:`~bgfdi_cli.params.ParameterSet` and fault trajectories into its arrays and wraps the result
in a :class:`SimResult`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from bgfdi_cli import WHEELS
from bgfdi_cli.config import CHAIN_KEYS
from bgfdi_cli.params import ParameterSet
from bgfdi_cli.simulation import _kernel

#: Default RK4 sub-step factor: h = K_TAU / λmax (RK4 is stable up to 2.78).
K_TAU = 0.5
#: Default cap on the sub-step [s]: keeps the 20 Hz shaft mode and the electrical part accurate.
H_MAX = 2.5e-4

#: PI speed controller defaults: Kp [V/(m/s)], Ki [V/m], feed-forward [V/(m/s)].
PI_GAINS = (60.0, 60.0, 3.6)


class Trajectories(Protocol):
    """Time-varying fault inputs of the plant, one row per output sample (piecewise constant).

    ``chain`` (n, 4, 8): additive offsets to Θ = [L, R, ke, Je, fe, K, Js, fs];
    ``rho`` (n, 4): additive offsets to the wheel radius [m];
    ``Fx_ext`` (n, 4): external load force on each wheel [N].
    """

    chain: np.ndarray
    rho: np.ndarray
    Fx_ext: np.ndarray


@dataclass(frozen=True)
class SimResult:
    """True (noise-free) plant trajectories at the output sample times.

    Attributes
    ----------
    time : ndarray, shape (n,) — sample time [s], from 0
    voltage : ndarray, shape (n, 4) — armature voltage applied from ``time[k]`` to ``time[k+1]`` [V]
    current : ndarray, shape (n, 4) — armature current i [A]
    motor_angle, wheel_angle : ndarray, shape (n, 4) — θe, θs [rad]
    motor_speed, wheel_speed : ndarray, shape (n, 4) — θ̇e, θ̇s [rad/s]
    Fx : ndarray, shape (n, 4) — tire–road force [N] (zero on the lift)
    speed, yaw_rate, x, y, heading : ndarray, shape (n,) — v [m/s], r [rad/s], pose [m, m, rad]
    rho : ndarray, shape (n, 4) — true wheel radius [m] (nominal + fault; read-only)
    theta : ndarray, shape (n, 4, 8) — true chain parameters Θ (nominal + fault; read-only, a
        broadcast view when there is no fault)
    lift : bool — wheels free (Fx = 0, vehicle still)
    v_ref : ndarray, shape (n,) or None — speed set-point of a road drive [m/s]
    substeps : int — total RK4 sub-steps taken (diagnostics)
    road_segment : ndarray, shape (n,) int, or None — index of the scenario's road segment in force
        from ``time[k]`` (−1: the configuration's surface, level); None without road segments
    yaw_ref : ndarray, shape (n,) or None — yaw-rate set-point of a steered drive [rad/s]
    body_force : ndarray, shape (n, 2) or None — the body force [N] and yaw moment [N·m] applied
        from ``time[k]`` (a replay's road load, :func:`replay`); None when there was none
    """

    time: np.ndarray
    voltage: np.ndarray
    current: np.ndarray
    motor_angle: np.ndarray
    wheel_angle: np.ndarray
    motor_speed: np.ndarray
    wheel_speed: np.ndarray
    Fx: np.ndarray
    speed: np.ndarray
    yaw_rate: np.ndarray
    x: np.ndarray
    y: np.ndarray
    heading: np.ndarray
    rho: np.ndarray
    theta: np.ndarray
    lift: bool
    v_ref: np.ndarray | None = None
    substeps: int = 0
    road_segment: np.ndarray | None = None
    yaw_ref: np.ndarray | None = None
    body_force: np.ndarray | None = None

    @property
    def n(self) -> int:
        """Number of samples."""
        return int(self.time.shape[0])

    def state(self, k: int) -> np.ndarray:
        """The full plant state at sample ``k``, shape (25,) (layout of :mod:`._kernel`)."""
        x = np.empty(_kernel.NX)
        for j in range(4):
            x[5 * j:5 * j + 5] = (self.current[k, j], self.motor_angle[k, j], self.motor_speed[k, j],
                                  self.wheel_angle[k, j], self.wheel_speed[k, j])
        x[20:] = (self.speed[k], self.yaw_rate[k], self.heading[k], self.x[k], self.y[k])
        return x


def vehicle_vector(params: ParameterSet) -> np.ndarray:
    """Vehicle and tire constants in the kernel's layout (:data:`._kernel.VP_LAYOUT`), shape (14,)."""
    v, tr = params.vehicle, params.tire
    vals = {"N": v.N, "mass": v.mass, "Iz": v.Iz, "track": v.track, "Crr": v.Crr, "CdA": v.CdA,
            "rho_air": v.rho_air, "g": v.g, "c_yaw": v.c_yaw, "c1": tr.c1, "c2": tr.c2, "c3": tr.c3,
            "v_eps": tr.v_eps, "Fz": v.Fz}
    return np.array([vals[k] for k in _kernel.VP_LAYOUT], dtype=float)


def chain_matrix(params: ParameterSet) -> np.ndarray:
    """Nominal Θ of every wheel, shape (4, 8), rows fl fr rl rr, columns ``CHAIN_KEYS``."""
    return np.stack([params.nominal(k) for k in CHAIN_KEYS], axis=1).astype(float)


def rest_state(params: ParameterSet | None = None) -> np.ndarray:
    """The vehicle at rest, shafts untwisted, all angles zero: shape (25,)."""
    return np.zeros(_kernel.NX)


def _fault_arrays(trajectories: Trajectories | None, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    if trajectories is None:
        return np.zeros((1, 4, 8)), np.zeros((1, 4)), np.zeros((1, 4))
    chain = np.ascontiguousarray(trajectories.chain, dtype=float)
    rho = np.ascontiguousarray(trajectories.rho, dtype=float)
    fext = np.ascontiguousarray(trajectories.Fx_ext, dtype=float)
    for name, arr, shape in (("chain", chain, (4, 8)), ("rho", rho, (4,)), ("Fx_ext", fext, (4,))):
        if arr.shape[1:] != shape or arr.shape[0] not in (1, n):
            raise ValueError(f"trajectories.{name} has shape {arr.shape}, expected ({n}, {shape})")
    return chain, rho, fext


def _run(params: ParameterSet, time: np.ndarray, x0: np.ndarray, *, lift: bool, mode: int,
         voltage: np.ndarray | None, v_ref: np.ndarray | None, trajectories: Trajectories | None,
         gains: tuple[float, float, float] = PI_GAINS, h_max: float = H_MAX,
         k_tau: float = K_TAU, road: np.ndarray | None = None,
         yaw_ref: np.ndarray | None = None, body: np.ndarray | None = None,
         track: np.ndarray | None = None) -> SimResult:
    t = np.ascontiguousarray(time, dtype=float)
    n = t.shape[0]
    if n < 1 or (n > 1 and not np.all(np.diff(t) > 0)):
        raise ValueError("time must be non-empty and strictly increasing")
    u_in = np.zeros((n, 4)) if voltage is None else np.ascontiguousarray(voltage, dtype=float)
    if u_in.shape != (n, 4):
        raise ValueError(f"voltage has shape {u_in.shape}, expected ({n}, 4)")
    vr = np.zeros(n) if v_ref is None else np.ascontiguousarray(v_ref, dtype=float)
    x0 = np.ascontiguousarray(x0, dtype=float)
    if x0.shape != (_kernel.NX,):
        raise ValueError(f"x0 has shape {x0.shape}, expected ({_kernel.NX},)")
    if lift:
        x0 = x0.copy()
        x0[20:22] = 0.0  # vehicle still on the lift
    d_theta, d_rho, fext = _fault_arrays(trajectories, n)
    theta_n = chain_matrix(params)
    rho_n = params.rho().astype(float)
    road_tab = np.zeros((0, 7)) if road is None else np.ascontiguousarray(road, dtype=float)
    if road_tab.ndim != 2 or road_tab.shape[1] != 7:
        raise ValueError(f"road has shape {road_tab.shape}, expected (m, 7)")
    yr = np.zeros(n) if yaw_ref is None else np.ascontiguousarray(yaw_ref, dtype=float)
    if yr.shape != (n,):
        raise ValueError(f"yaw_ref has shape {yr.shape}, expected ({n},)")
    body_tab = np.zeros((1, 2)) if body is None else np.ascontiguousarray(body, dtype=float)
    track_tab = np.full((1, 2), np.nan) if track is None else np.ascontiguousarray(track, dtype=float)
    for name, arr in (("body", body_tab), ("track", track_tab)):
        if arr.ndim != 2 or arr.shape[1] != 2 or arr.shape[0] not in (1, n):
            raise ValueError(f"{name} has shape {arr.shape}, expected ({n}, 2)")
    X, U, FX, SEG, nsub, FB = _kernel.integrate(
        t, x0, u_in, mode, vr, np.array(gains, dtype=float), float(params.vehicle.supply_voltage),
        theta_n, d_theta, rho_n, d_rho, fext, vehicle_vector(params), bool(lift), float(h_max),
        float(k_tau), road_tab, yr, yaw_ref is not None and not lift, body_tab, track_tab,
    )
    return SimResult(
        time=t, voltage=U, current=X[:, 0:20:5], motor_angle=X[:, 1:20:5], motor_speed=X[:, 2:20:5],
        wheel_angle=X[:, 3:20:5], wheel_speed=X[:, 4:20:5], Fx=FX, speed=X[:, 20], yaw_rate=X[:, 21],
        heading=X[:, 22], x=X[:, 23], y=X[:, 24],
        rho=np.broadcast_to(rho_n[None, :] + d_rho, (n, 4)),
        theta=np.broadcast_to(theta_n[None, :, :] + d_theta, (n, 4, 8)), lift=bool(lift),
        v_ref=None if v_ref is None else vr, substeps=int(nsub),
        road_segment=SEG if road_tab.shape[0] else None, yaw_ref=None if yaw_ref is None else yr,
        body_force=FB if (body is not None or track is not None) and not lift else None,
    )


def replay(params: ParameterSet, time: np.ndarray, voltage: np.ndarray, x0: np.ndarray, *,
           lift: bool, trajectories: Trajectories | None = None, h_max: float = H_MAX,
           k_tau: float = K_TAU, road: np.ndarray | None = None, track: np.ndarray | None = None,
           body: np.ndarray | None = None) -> SimResult:
    """Open-loop replay: drive the plant with given (e.g. logged) voltages.

    Parameters
    ----------
    params : ParameterSet — per-wheel chain parameters and the vehicle
    time : ndarray, shape (n,) — sample times [s], strictly increasing (need not be uniform)
    voltage : ndarray, shape (n, 4) — armature voltage [V], held constant over [t_k, t_k+1)
    x0 : ndarray, shape (25,) — initial state (:func:`initial_state_from_log`, :func:`rest_state`)
    lift : bool — wheels free (Fx = 0, vehicle still)
    trajectories : fault trajectories (``.chain`` (n,4,8), ``.rho`` (n,4), ``.Fx_ext`` (n,4)) or None
    road : ndarray, shape (m, 7), optional — road segments (``scenario.road_table``; §2.2)
    track : ndarray, shape (n, 2), optional — a vehicle speed [m/s] and yaw rate [rad/s] to
        follow (NaN: a column or sample not followed): the body force and yaw moment that reach
        them from sample to sample are estimated on the way (the road load the model lacks) and
        returned as ``body_force``
    body : ndarray, shape (n, 2), optional — a body force [N] and yaw moment [N·m] to apply
        (another replay's ``body_force``); a followed sample of ``track`` overrides it

    Identical inputs give bitwise identical outputs; a zero trajectory gives exactly the healthy run.
    Neither ``track`` nor ``body`` acts on the lift.
    """
    return _run(params, time, x0, lift=lift, mode=_kernel.OPEN_LOOP, voltage=voltage, v_ref=None,
                trajectories=trajectories, h_max=h_max, k_tau=k_tau, road=road, body=body, track=track)


def run_closed_loop(params: ParameterSet, time: np.ndarray, v_ref: np.ndarray, x0: np.ndarray, *,
                    per_wheel: bool = False, trajectories: Trajectories | None = None,
                    gains: tuple[float, float, float] = PI_GAINS, h_max: float = H_MAX,
                    k_tau: float = K_TAU, road: np.ndarray | None = None,
                    yaw_ref: np.ndarray | None = None) -> SimResult:
    """Road drive under the PI speed controller, sampled at the output rate.

    ``v_ref`` (n,) [m/s] is the set-point at each sample. Common mode (default): one voltage for all
    four motors, feedback on the vehicle speed. ``per_wheel``: each motor has its own PI on ρn·ωs.
    Voltages saturate at ± the supply voltage; the integrator stops while saturated.
    The controller sees the true speeds (an ideal speed estimate): sensor noise and sensor faults
    act on the log only (:func:`measure`), never on the drive.

    ``road`` (m, 7): road segments (``scenario.road_table``: surface and grade by time or distance);
    ``yaw_ref`` (n,) [rad/s]: a yaw-rate set-point the steering follows (a cornering drive).
    """
    mode = _kernel.PER_WHEEL_PI if per_wheel else _kernel.COMMON_PI
    return _run(params, time, x0, lift=False, mode=mode, voltage=None, v_ref=v_ref,
                trajectories=trajectories, gains=gains, h_max=h_max, k_tau=k_tau, road=road,
                yaw_ref=yaw_ref)


def _slope(t: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Least-squares slope of y (m, 4) against t (m,).

    ``y`` is taken row-major first: numpy sums a contiguous column pairwise and a strided one
    row by row, so the mean's last bit (and a replay's initial state) would depend on the layout
    of the log's arrays (column-major from ``read_log``, row-major elsewhere).
    """
    y = np.ascontiguousarray(y, dtype=float)
    tc = t - t.mean()
    den = float(tc @ tc)
    if den == 0.0:
        return np.zeros(y.shape[1])
    return tc @ (y - y.mean(axis=0)) / den


def initial_state_from_log(log: Any, params: ParameterSet, *, lift: bool | None = None,
                           window: int = 11) -> np.ndarray:
    """Plant state (25,) at a log's first sample, for :func:`replay`.

    Current and angles are the logged values (the logged twist θe − N·θs is kept); speeds are the
    least-squares slopes of the angles over the first ``window`` samples; vehicle speed, yaw rate
    and pose come from the log when present (speed otherwise from the wheels, ρn·θ̇s averaged);
    ``lift`` (default: the log has no ``speed``) zeroes the vehicle state.
    """
    m = max(2, min(window, log.n))
    t = np.asarray(log.time[:m], dtype=float)
    we = _slope(t, np.asarray(log.motor_angle[:m], dtype=float))
    ws = _slope(t, np.asarray(log.wheel_angle[:m], dtype=float))
    x0 = np.zeros(_kernel.NX)
    for j in range(len(WHEELS)):
        x0[5 * j:5 * j + 5] = (log.current[0, j], log.motor_angle[0, j], we[j],
                               log.wheel_angle[0, j], ws[j])
    veh = log.vehicle
    if lift is None:
        lift = "speed" not in veh
    if not lift:
        x0[20] = float(veh["speed"][0]) if "speed" in veh else float(np.mean(params.rho() * ws))
        x0[21] = float(veh["yaw_rate"][0]) if "yaw_rate" in veh else 0.0
        x0[22] = float(veh["heading"][0]) if "heading" in veh else 0.0
        x0[23] = float(veh["x"][0]) if "x" in veh else 0.0
        x0[24] = float(veh["y"][0]) if "y" in veh else 0.0
    return x0
