"""Compiled plant kernel: right-hand side of the four traction chains and the vehicle, and a
sub-stepped RK4 integrator with piecewise-constant (sampled) inputs and an optional speed controller.

State vector ``x``, shape (25,):

    x[5j + 0] = i_j     armature current [A]          (wheel j = 0..3, order fl fr rl rr)
    x[5j + 1] = θe_j    motor angle [rad]
    x[5j + 2] = ωe_j    motor speed [rad/s]
    x[5j + 3] = θs_j    wheel angle [rad]
    x[5j + 4] = ωs_j    wheel speed [rad/s]
    x[20] = v  vehicle speed [m/s],  x[21] = r  yaw rate [rad/s],  x[22] = ψ  heading [rad],
    x[23] = x, x[24] = y  position [m]

Per-wheel parameters ``theta``, shape (4, 8): Θ = [L, R, ke, Je, fe, K, Js, fs] (docs/design.md §5).
Vehicle constants ``vp``, shape (14,): see :data:`VP_LAYOUT` (built in ``_plant.py``).

Field conditions (docs/design.md §2.2), per input sample in the environment vector ``env``, shape
(7,), see :data:`ENV_LAYOUT`: the surface's Burckhardt set (the configuration's ``vp[9:12]`` outside
every road segment), cos α and sin α of the road grade α (the normal load is Fz·cos α, gravity
adds −m·g·sin α, rolling resistance scales with cos α), and the yaw-rate set-point of a steered
drive. A steered drive (``steer``) replaces the yaw balance of the longitudinal forces by the
steering's first-order response dr/dt = (r_ref − r)/TAU_STEER: the lateral forces that turn the
vehicle are not modelled, the wheels' ground speeds keep the kinematics of the ARRs,
vw = v ∓ (track/2)·r. Road segments are rows of ``road`` (m, 7), ``scenario.ROAD_COLUMNS``: by
time from the start or by travelled distance (the odometer ∫|v|dt, trapezoidal per sample); the
later of overlapping segments wins; the four wheels change surface together.

Stiffness (docs/design.md §2): near standstill the slip dynamics have an eigenvalue of about
``Fz·c1·c2/v_eps · (ρ²/Js + 4/m + track²/Iz)`` ≈ 1.7e4 1/s (τ ≈ 60 µs). The integrator chooses its
sub-step on every input sample from this bound evaluated at the current state, ``h = k_tau/λmax``
(``k_tau`` = 0.5, well inside RK4's stability limit of 2.78), capped by ``h_max``.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from bgfdi_cli.model.tire import mu

NX = 25

#: names of the entries of the vehicle-constant vector ``vp``
VP_LAYOUT: tuple[str, ...] = (
    "N", "mass", "Iz", "track", "Crr", "CdA", "rho_air", "g", "c_yaw", "c1", "c2", "c3", "v_eps", "Fz",
)

#: names of the entries of the per-sample environment vector ``env``
ENV_LAYOUT: tuple[str, ...] = ("c1", "c2", "c3", "cos_grade", "sin_grade", "yaw_ref", "steer")
NENV = 7
#: time constant of the steering's yaw-rate response in a steered drive [s]
TAU_STEER = 0.2

# controller modes
OPEN_LOOP = 0
COMMON_PI = 1
PER_WHEEL_PI = 2


@njit(cache=True)
def tire_forces(x, rho, vp, lift, fx_out, env):  # pragma: no cover - compiled
    """Tire–road force of each wheel [N] into ``fx_out`` (4,); zero on the lift."""
    if lift:
        for j in range(4):
            fx_out[j] = 0.0
        return
    c1 = env[0]
    c2 = env[1]
    c3 = env[2]
    v_eps = vp[12]
    fz = vp[13] * env[3]  # Fz·cos α
    half = 0.5 * vp[3]
    v = x[20]
    r = x[21]
    for j in range(4):
        # vw = v ∓ (track/2)·r, left −, right + (docs/design.md §2); wheels 0, 2 are left
        vw = v - half * r if (j % 2) == 0 else v + half * r
        vr = rho[j] * x[5 * j + 4]  # ρ·θ̇s
        den = max(abs(vr), abs(vw), v_eps)
        lam = (vr - vw) / den  # λ = (ρ·θ̇s − vw) / max(|ρ·θ̇s|, |vw|, v_eps)
        fx_out[j] = fz * mu(lam, c1, c2, c3)  # Fx = Fz·μ(λ), μ(λ) = sign(λ)·(c1·(1 − e^(−c2·|λ|)) − c3·|λ|)


@njit(cache=True)
def rhs(x, u, theta, rho, fext, vp, lift, dx, fx, env, fb):  # pragma: no cover - compiled
    """dx/dt of the plant (docs/design.md §2) into ``dx`` (25,); tire forces into ``fx`` (4,).

    ``fb`` (2,): a force on the body [N] (forward positive) and a yaw moment [N·m] (left positive)
    the model does not otherwise know (a replay's road load, :func:`integrate`); zeros in a
    simulated drive."""
    n_gear = vp[0]
    tire_forces(x, rho, vp, lift, fx, env)
    for j in range(4):
        L = theta[j, 0]
        R = theta[j, 1]
        ke = theta[j, 2]
        Je = theta[j, 3]
        fe = theta[j, 4]
        K = theta[j, 5]
        Js = theta[j, 6]
        fs = theta[j, 7]
        b = 5 * j
        i = x[b]
        we = x[b + 2]
        ws = x[b + 4]
        twist = x[b + 1] - n_gear * x[b + 3]  # Δθ = θe − N·θs
        dx[b] = (u[j] - R * i - ke * we) / L  # L·di/dt = u − R·i − ke·θ̇e
        dx[b + 1] = we
        dx[b + 2] = (ke * i - fe * we - K * twist) / Je  # Je·θ̈e = ke·i − fe·θ̇e − K·Δθ
        dx[b + 3] = ws
        # Js·θ̈s = N·K·Δθ − fs·θ̇s − ρ·(Fx + Fx_ext)
        dx[b + 4] = (n_gear * K * twist - fs * ws - rho[j] * (fx[j] + fext[j])) / Js
    if lift:
        for k in range(20, NX):
            dx[k] = 0.0
        return
    m = vp[1]
    iz = vp[2]
    half = 0.5 * vp[3]
    v = x[20]
    r = x[21]
    psi = x[22]
    # m·dv/dt = ΣFx − Crr·m·g·cos α·tanh(v/0.1) − ½·ρ_air·CdA·v·|v| − m·g·sin α
    dx[20] = (fx[0] + fx[1] + fx[2] + fx[3] - vp[4] * m * vp[7] * math.tanh(v / 0.1) * env[3]
              - 0.5 * vp[6] * vp[5] * v * abs(v) - m * vp[7] * env[4] + fb[0]) / m
    if env[6] > 0.0:
        # steered: dr/dt = (r_ref − r)/τ
        dx[21] = (env[5] - r) / TAU_STEER
    else:
        # Iz·dr/dt = (track/2)·(Fx_fr + Fx_rr − Fx_fl − Fx_rl) − c_yaw·r
        dx[21] = (half * (fx[1] + fx[3] - fx[0] - fx[2]) - vp[8] * r + fb[1]) / iz
    dx[22] = r  # dψ/dt = r
    dx[23] = v * math.cos(psi)  # dx/dt = v·cos ψ
    dx[24] = v * math.sin(psi)  # dy/dt = v·sin ψ


@njit(cache=True)
def _lambda_max(x, theta, rho, vp, lift, env):  # pragma: no cover - compiled
    """Bound on the fastest (slip) eigenvalue at state ``x`` [1/s]."""
    if lift:
        return 0.0
    c1c2 = env[0] * env[1]
    v_eps = vp[12]
    fz = vp[13] * env[3]
    half = 0.5 * vp[3]
    v = x[20]
    r = x[21]
    lam = 0.0
    for j in range(4):
        vw = v - half * r if (j % 2) == 0 else v + half * r
        vr = rho[j] * x[5 * j + 4]
        # the denominator can only shrink by a little within one input sample: 20 % margin
        den = max(0.8 * max(abs(vr), abs(vw)), v_eps)
        k = fz * c1c2 / den
        lj = k * (rho[j] * rho[j] / theta[j, 6] + 4.0 / vp[1] + 4.0 * half * half / vp[2])
        if lj > lam:
            lam = lj
    return lam


@njit(cache=True)
def _rk4_interval(x, u, theta, rho, fext, vp, lift, dt, h_max, k_tau,
                  k1, k2, k3, k4, xt, fx, env, fb):  # pragma: no cover - compiled
    """Advance ``x`` in place by ``dt`` with constant inputs; returns the number of sub-steps."""
    lam = _lambda_max(x, theta, rho, vp, lift, env)
    h = h_max
    if lam > 0.0 and k_tau / lam < h:
        h = k_tau / lam
    nsub = int(math.ceil(dt / h - 1e-9))
    if nsub < 1:
        nsub = 1
    h = dt / nsub
    n = x.shape[0]
    for _ in range(nsub):
        rhs(x, u, theta, rho, fext, vp, lift, k1, fx, env, fb)
        for q in range(n):
            xt[q] = x[q] + 0.5 * h * k1[q]
        rhs(xt, u, theta, rho, fext, vp, lift, k2, fx, env, fb)
        for q in range(n):
            xt[q] = x[q] + 0.5 * h * k2[q]
        rhs(xt, u, theta, rho, fext, vp, lift, k3, fx, env, fb)
        for q in range(n):
            xt[q] = x[q] + h * k3[q]
        rhs(xt, u, theta, rho, fext, vp, lift, k4, fx, env, fb)
        for q in range(n):
            x[q] = x[q] + h / 6.0 * (k1[q] + 2.0 * k2[q] + 2.0 * k3[q] + k4[q])
    return nsub


@njit(cache=True)
def integrate(t, x0, u_in, mode, v_ref, gains, u_max, theta_n, d_theta, rho_n, d_rho, fext_in,
              vp, lift, h_max, k_tau, road, yaw_ref, steer, body_in, track):  # pragma: no cover - compiled
    """Simulate over the sample times ``t`` (n,).

    Inputs are piecewise constant over ``[t_k, t_k+1)``. ``mode`` OPEN_LOOP uses ``u_in`` (n, 4);
    COMMON_PI / PER_WHEEL_PI compute the voltage at each ``t_k`` with a PI on ``v_ref`` (n,)
    [m/s]: common (one voltage, feedback on the vehicle speed) or per wheel (feedback ρn·ωs),
    ``gains = [Kp, Ki, u_ff_per_mps]``, saturation ±``u_max`` with conditional-integration
    anti-windup. ``d_theta`` (n or 1, 4, 8), ``d_rho`` (n or 1, 4), ``fext_in`` (n or 1, 4) are the
    additive fault offsets (first axis of length 1 = constant). ``road`` (m, 7): the road segments
    (module docstring; m = 0: the configuration's surface, level); ``yaw_ref`` (n,) [rad/s]: the
    yaw-rate set-point, followed when ``steer``.

    ``body_in`` (n or 1, 2): a body force [N] and yaw moment [N·m] held over ``[t_k, t_k+1)``
    (the road load a replay estimates, :func:`rhs`). ``track`` (n or 1, 2): the vehicle speed
    [m/s] and yaw rate [rad/s] a replay must follow (NaN: not followed; a first axis of length 1
    with NaN follows nothing); on every sample where the next target is given, the body force
    (yaw moment) replaces ``body_in``'s and is the one that reaches that target at ``t_k+1``
    with the model's forces at ``t_k`` (dead-beat):

        Fb,k = m·(v_target,k+1 − v_k)/Δt − (ΣFx − rolling − aero − m·g·sin α)(x_k)
        Mb,k = Iz·(r_target,k+1 − r_k)/Δt − ((track/2)·(Fx_fr + Fx_rr − Fx_fl − Fx_rl) − c_yaw·r)(x_k)

    Returns ``(X (n, 25), U (n, 4), FX (n, 4), SEG (n,), nsub_total, FB (n, 2))`` — states and
    tire forces at ``t_k``, the voltage applied from ``t_k``, the road segment in force from
    ``t_k`` (−1: none), the body force and yaw moment applied from ``t_k``.
    """
    n = t.shape[0]
    X = np.empty((n, NX))
    U = np.empty((n, 4))
    FX = np.empty((n, 4))
    x = x0.copy()
    theta = np.empty((4, 8))
    rho = np.empty(4)
    fext = np.empty(4)
    u = np.zeros(4)
    integ = np.zeros(4)
    k1 = np.empty(NX)
    k2 = np.empty(NX)
    k3 = np.empty(NX)
    k4 = np.empty(NX)
    xt = np.empty(NX)
    fx = np.empty(4)
    env = np.zeros(NENV)
    SEG = np.empty(n, dtype=np.int64)
    FB = np.zeros((n, 2))
    fb = np.zeros(2)
    odo = 0.0  # travelled distance ∫|v|dt [m]
    kp = gains[0]
    ki = gains[1]
    kff = gains[2]
    nsub_total = 0
    for k in range(n):
        kt = k if d_theta.shape[0] > 1 else 0
        kr = k if d_rho.shape[0] > 1 else 0
        kf = k if fext_in.shape[0] > 1 else 0
        for j in range(4):
            for q in range(8):
                theta[j, q] = theta_n[j, q] + d_theta[kt, j, q]
            rho[j] = rho_n[j] + d_rho[kr, j]
            fext[j] = fext_in[kf, j]
        for q in range(NX):
            X[k, q] = x[q]
        seg = -1
        for q in range(road.shape[0]):
            pos = odo if road[q, 0] > 0.5 else t[k]
            if road[q, 1] <= pos < road[q, 2]:
                seg = q  # the later of overlapping segments wins
        SEG[k] = seg
        if seg < 0:
            env[0] = vp[9]
            env[1] = vp[10]
            env[2] = vp[11]
            env[3] = 1.0
            env[4] = 0.0
        else:
            env[0] = road[seg, 3]
            env[1] = road[seg, 4]
            env[2] = road[seg, 5]
            alpha = math.atan(road[seg, 6])
            env[3] = math.cos(alpha)
            env[4] = math.sin(alpha)
        env[5] = yaw_ref[k] if steer else 0.0
        env[6] = 1.0 if steer else 0.0
        tire_forces(x, rho, vp, lift, fx, env)
        for j in range(4):
            FX[k, j] = fx[j]
        dt = t[k + 1] - t[k] if k + 1 < n else 0.0
        if mode == OPEN_LOOP:
            for j in range(4):
                u[j] = u_in[k, j]
        elif mode == COMMON_PI:
            e = v_ref[k] - x[20]
            uc = kff * v_ref[k] + kp * e + integ[0]
            if uc > u_max:
                uc = u_max
            elif uc < -u_max:
                uc = -u_max
            else:
                integ[0] += ki * e * dt  # integrate only when not saturated (anti-windup)
            for j in range(4):
                u[j] = uc
        else:
            for j in range(4):
                e = v_ref[k] - rho_n[j] * x[5 * j + 4]
                uj = kff * v_ref[k] + kp * e + integ[j]
                if uj > u_max:
                    uj = u_max
                elif uj < -u_max:
                    uj = -u_max
                else:
                    integ[j] += ki * e * dt
                u[j] = uj
        for j in range(4):
            U[k, j] = u[j]
        kb = k if body_in.shape[0] > 1 else 0
        fb[0] = body_in[kb, 0]
        fb[1] = body_in[kb, 1]
        if k + 1 < n and track.shape[0] > 1 and not lift:
            m = vp[1]
            v = x[20]
            r = x[21]
            if not math.isnan(track[k + 1, 0]):
                # the model's own longitudinal force on the body at x_k (rhs, without fb)
                f_model = (fx[0] + fx[1] + fx[2] + fx[3] - vp[4] * m * vp[7] * math.tanh(v / 0.1) * env[3]
                           - 0.5 * vp[6] * vp[5] * v * abs(v) - m * vp[7] * env[4])
                fb[0] = m * (track[k + 1, 0] - v) / dt - f_model
            if not math.isnan(track[k + 1, 1]) and env[6] <= 0.0:
                m_model = 0.5 * vp[3] * (fx[1] + fx[3] - fx[0] - fx[2]) - vp[8] * r
                fb[1] = vp[2] * (track[k + 1, 1] - r) / dt - m_model
        FB[k, 0] = fb[0]
        FB[k, 1] = fb[1]
        if k + 1 < n:
            v0 = abs(x[20])
            nsub_total += _rk4_interval(x, u, theta, rho, fext, vp, lift, dt, h_max, k_tau,
                                        k1, k2, k3, k4, xt, fx, env, fb)
            odo += 0.5 * (v0 + abs(x[20])) * dt
    return X, U, FX, SEG, nsub_total, FB
