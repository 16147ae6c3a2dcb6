"""The ROM's equations in CasADi: Euler-Lagrange dynamics, the ground, the integrators.

``build_symbolic(n_surf, integrator, foot_contact)`` returns every SX / MX function of the
model with the parameter vector (``sim.rom_params``) as an input; ``sim.rom_codegen``
compiles them.  The physics is documented in ``sim.rom``; the feet's bristle contact
(``foot_contact="bristle"``) in ``_foot_force``.
"""

from __future__ import annotations

import math

from mmplan.sim import power_model as pm
from mmplan.sim.rom_params import BIG, LEG_SIDE, NU, NX, E, P, U, X, friction_base, leg, n_params

ADV_CHUNKS = (200, 100, 50, 20, 10, 8, 5, 4, 2, 1)
# -, beta of the feet's bristles (_foot_force): below beta g(v) / sigma_0 a bristle is purely elastic
BRISTLE_ELASTIC_FRAC = 0.95
SEQ_LEN = 500  # integration steps per compiled rollout call
TROT_CTRL_STEPS = (1, 2, 4, 5, 8, 10)  # integration steps per control period the compiled trot supports (ZOH)
TROT_SEQ = 200  # control periods per compiled trot call


def _rot_zyx(ca, th):
    """R = Rz(yaw) Ry(pitch) Rx(roll), body -> world."""
    r, p, y = th[0], th[1], th[2]
    cr, sr, cp, sp, cy, sy = ca.cos(r), ca.sin(r), ca.cos(p), ca.sin(p), ca.cos(y), ca.sin(y)
    Rx = ca.vertcat(ca.horzcat(1, 0, 0), ca.horzcat(0, cr, -sr), ca.horzcat(0, sr, cr))
    Ry = ca.vertcat(ca.horzcat(cp, 0, sp), ca.horzcat(0, 1, 0), ca.horzcat(-sp, 0, cp))
    Rz = ca.vertcat(ca.horzcat(cy, -sy, 0), ca.horzcat(sy, cy, 0), ca.horzcat(0, 0, 1))
    return Rz @ Ry @ Rx


def _leg_dir(ca, phi, psi):
    """e = R_x(phi) R_y(psi) (-z)."""
    return ca.vertcat(-ca.sin(psi), ca.sin(phi) * ca.cos(psi), -ca.cos(phi) * ca.cos(psi))


def _surface_under(ca, p, Pv, n_surf):
    """(z of the surface under the contact point p, its mu_s, its mu_c): the highest surface whose
    rectangle contains p and whose top is at most max_pen above it, the later one at equal height
    (a patch over the ground); -BIG and the model's coefficients where there is none."""
    mu_s, mu_c, max_pen = Pv[P.ground][2], Pv[P.ground][3], Pv[P.ground][7]
    z_eff = -BIG
    base, fbase = P.surfaces, friction_base(n_surf)
    for s in range(n_surf):
        z_s, x0, y0, x1, y1 = (Pv[base + 5 * s + j] for j in range(5))
        cand = ca.logic_and(
            ca.logic_and(ca.logic_and(p[0] >= x0, p[0] <= x1), ca.logic_and(p[1] >= y0, p[1] <= y1)),
            p[2] >= z_s - max_pen,
        )
        win = ca.logic_and(cand, z_s >= z_eff) if s else cand
        z_eff = ca.if_else(win, z_s, z_eff)
        mu_s = ca.if_else(win, Pv[fbase + 2 * s], mu_s)
        mu_c = ca.if_else(win, Pv[fbase + 2 * s + 1], mu_c)
    return z_eff, mu_s, mu_c


def _normal_force(ca, p, v, Pv, n_surf):
    """The normal spring-damper of eq. 3: (f_z, touching, pushing, df_z/dp_z, df_z/dv_z, mu_s, mu_c)."""
    k_p, k_d = Pv[P.ground][0], Pv[P.ground][1]
    z_eff, mu_s, mu_c = _surface_under(ca, p, Pv, n_surf)
    pen = z_eff - p[2]
    touching = pen > 0
    fz_raw = k_p * pen - k_d * v[2]
    pushing = ca.logic_and(touching, fz_raw > 0)
    fz = ca.if_else(pushing, fz_raw, 0)
    return fz, touching, pushing, ca.if_else(pushing, -k_p, 0), ca.if_else(pushing, -k_d, 0), mu_s, mu_c


def _ground_force(ca, p, v, Pv, n_surf):
    """Ground reaction force (world) on a landing skid at p moving at v (paper eq. 3, sgn ~ tanh(v / v_reg)).

    Returns (f (3,), touching, df/dp (3,3), df/dv (3,3)); the derivatives feed
    the integrator's approximate Jacobian.
    """
    v_s, mu_v, v_reg = Pv[P.ground][4], Pv[P.ground][5], Pv[P.ground][6]
    fz, touching, _, dfz_dpz, dfz_dvz, mu_s, mu_c = _normal_force(ca, p, v, Pv, n_surf)
    visc = ca.if_else(touching, mu_v, 0)
    inv_vreg = 1.0 / ca.fmax(v_reg, 1e-300)

    def fric(w):
        """friction along one axis, d/dfz and d/dw"""
        # off the ground the force is 0 anyway; a zero argument makes exp/tanh cheap there
        w = ca.if_else(touching, w, 0)
        ex = ca.exp(-(w**2) / v_s**2)
        mu = mu_c + (mu_s - mu_c) * ex
        th = ca.tanh(w * inv_vreg)
        sg = ca.if_else(v_reg > 0, th, ca.sign(w))
        f = -mu * fz * sg - visc * w
        df_dfz = -mu * sg
        # secant slope f/w (not the tangent): the linearly implicit step then treats
        # friction as an implicit damper and never overshoots through v = 0.
        wr = w * inv_vreg
        sg_over_w = ca.if_else(
            v_reg > 0, ca.if_else(ca.fabs(wr) < 1e-4, 1 - wr**2 / 3, th / ca.if_else(wr == 0, 1, wr)) * inv_vreg, 0
        )
        df_dw = -fz * mu * sg_over_w - visc
        return f, df_dfz, df_dw

    fx, dfx_dfz, dfx_dvx = fric(v[0])
    fy, dfy_dfz, dfy_dvy = fric(v[1])
    Z = 0
    dfdp = ca.vertcat(
        ca.horzcat(Z, Z, dfx_dfz * dfz_dpz), ca.horzcat(Z, Z, dfy_dfz * dfz_dpz), ca.horzcat(Z, Z, dfz_dpz)
    )
    dfdv = ca.vertcat(
        ca.horzcat(dfx_dvx, Z, dfx_dfz * dfz_dvz), ca.horzcat(Z, dfy_dvy, dfy_dfz * dfz_dvz), ca.horzcat(Z, Z, dfz_dvz)
    )
    return ca.vertcat(fx, fy, fz), touching, dfdp, dfdv


def _foot_force(ca, p, v, zb, Pv, n_surf):
    """Ground reaction force (world) on a foot at p moving at v with bristle deflection zb = (z_x, z_y).

    The tangential law is the elasto-plastic bristle model (Dupont, Hayward, Armstrong &
    Altpeter 2002: LuGre without its drift below breakaway), with the load factored out as
    in LuGre's tyre form; per axis a in {x, y}, with sigma_0 = mu_s / breakaway and
    sigma_1 = sigma_0 damping (``ground.bristle_breakaway_m``, ``ground.bristle_damping_s``;
    mu_s the surface's, so a bristle deflects as far before it slides on ice as on rock)
    and r = sigma_0 z / g(v):

        g(v)   = mu_c + (mu_s - mu_c) exp(-v^2 / v_s^2)             (the Stribeck curve of eq. 3)
        alpha  = 0 for |r| <= beta, 1 for |r| >= 1, C1 cubic between (beta = BRISTLE_ELASTIC_FRAC)
        dz/dt  = v - alpha sigma_0 z max(v sgn(z), 0) / g(v)        while the foot presses (f_z > 0)
        dz/dt  = -z / tau_relax                                      otherwise (the bristle relaxes)
        f_a    = -f_z (sigma_0 z + sigma_1 dz/dt) - mu_v v

    Below beta g(v) / sigma_0 the bristle is a pure spring of stiffness sigma_0 f_z and
    damping sigma_1 f_z toward the point where the foot landed: any tangential force up to
    beta g f_z (at the deflection rates of a held foot, g = mu_s) is carried with no sliding
    at all, and unloading (v against z) is always elastic.  Sliding steadily (dz/dt = 0,
    alpha = 1, z = g(v) sgn(v) / sigma_0) the force is eq. 3 exactly, with the exact sign:
    -f_z g(v) sgn(v) - mu_v v.  Because the stiffness scales with the load, the body's
    tangential load shares among the stance feet as their normal loads do, and a foot
    being unloaded sheds its tangential force with its normal force.

    Returns (f (3,), touching, dz/dt (2,), df/dp (3,3), df/dv (3,3), df/dz (3,2), d(dz/dt)/dz (2,),
    d(dz/dt)/dv_a (2,)) -- the derivatives for the integrator's approximate Jacobian.
    """
    v_s, mu_v = Pv[P.ground][4], Pv[P.ground][5]
    breakaway, damping, tau_r = Pv[P.bristle][0], Pv[P.bristle][1], Pv[P.bristle][2]
    fz, touching, pushing, dfz_dpz, dfz_dvz, mu_s, mu_c = _normal_force(ca, p, v, Pv, n_surf)
    sig0 = mu_s / breakaway  # the bristle carries mu_s f_z at the breakaway deflection, on every surface
    sig1 = sig0 * damping
    visc = ca.if_else(touching, mu_v, 0)
    beta = BRISTLE_ELASTIC_FRAC

    def axis(w, z):
        """friction along one axis: f, df/dfz, df/dw, df/dz, dz/dt, d(dz/dt)/dz, d(dz/dt)/dw"""
        w = ca.if_else(touching, w, 0)  # a zero argument makes exp cheap off the ground
        gv = mu_c + (mu_s - mu_c) * ca.exp(-(w**2) / v_s**2)
        s = ca.fmin(ca.fmax((sig0 * ca.fabs(z) / gv - beta) / (1 - beta), 0), 1)
        alpha = s * s * (3 - 2 * s)
        w_on = ca.fmax(w * ca.sign(z), 0)  # the velocity that stretches the bristle further
        zd_press = w - alpha * sig0 * z * w_on / gv
        zd = ca.if_else(pushing, zd_press, -z / tau_r)
        dzd_dz = ca.if_else(pushing, ca.jacobian(zd_press, z), -1.0 / tau_r)
        dzd_dw = ca.if_else(pushing, ca.if_else(w * z > 0, 1 - alpha * sig0 * ca.fabs(z) / gv, 1), 0)
        f = -fz * (sig0 * z + sig1 * zd) - visc * w
        return f, -(sig0 * z + sig1 * zd), -fz * sig1 * dzd_dw - visc, -fz * (sig0 + sig1 * dzd_dz), zd, dzd_dz, dzd_dw

    fx, dfx_dfz, dfx_dvx, dfx_dz, zdx, dzx_dz, dzx_dv = axis(v[0], zb[0])
    fy, dfy_dfz, dfy_dvy, dfy_dz, zdy, dzy_dz, dzy_dv = axis(v[1], zb[1])
    Z = 0
    dfdp = ca.vertcat(
        ca.horzcat(Z, Z, dfx_dfz * dfz_dpz), ca.horzcat(Z, Z, dfy_dfz * dfz_dpz), ca.horzcat(Z, Z, dfz_dpz)
    )
    dfdv = ca.vertcat(
        ca.horzcat(dfx_dvx, Z, dfx_dfz * dfz_dvz), ca.horzcat(Z, dfy_dvy, dfy_dfz * dfz_dvz), ca.horzcat(Z, Z, dfz_dvz)
    )
    dfdz = ca.vertcat(ca.horzcat(dfx_dz, Z), ca.horzcat(Z, dfy_dz), ca.horzcat(Z, Z))
    return (ca.vertcat(fx, fy, fz), touching, ca.vertcat(zdx, zdy), dfdp, dfdv, dfdz,
            ca.vertcat(dzx_dz, dzy_dz), ca.vertcat(dzx_dv, dzy_dv))


def build_symbolic(n_surf: int, integrator: str, foot_contact: str = "regularised"):
    """All SX functions of the model for ``n_surf`` surfaces (parameters are inputs) and the feet's
    tangential ``foot_contact`` (``model.ground.foot_contact``): ``regularised`` (eq. 3 with sgn ~
    tanh(v / v_reg), as the skids; the bristle states stay 0) or ``bristle`` (``_foot_force``).

    M and h come from the Lagrangian by symbolic differentiation.  Contact and
    thruster points enter through their position Jacobians ``dp/dq_d = [I,
    (dR/dtheta_k) r]`` (so ``dpdot/dqdot_d`` of eq. 2; tests compare it with
    ``ca.jacobian``).
    """
    import casadi as ca

    x = ca.SX.sym("x", NX)
    u = ca.SX.sym("u", NU)
    Pv = ca.SX.sym("p", n_params(n_surf))
    m, g = Pv[P.mass], Pv[P.g]
    Ixx, Iyy, Izz = (Pv[P.inertia][k] for k in range(3))
    hips = [Pv[leg(P.hips, i)] for i in range(4)]
    d_t = Pv[P.d_t]
    skids = [Pv[leg(P.skids, i)] for i in range(4)]
    k_tau, t_max = Pv[P.k_tau], Pv[P.t_max]
    spin = [Pv[P.spin][i] for i in range(4)]
    dt, cos_lim, fom, rho, area = Pv[P.dt], Pv[P.cos_lim], Pv[P.fom], Pv[P.rho], Pv[P.area]
    q, qd, zb = x[X.q], x[X.qd], x[X.bristle]
    pos, th = x[X.pos], x[X.theta]
    pd, thd = x[X.vel], x[X.theta_dot]
    R = _rot_zyx(ca, th)
    dR = [ca.jacobian(ca.vec(R), th[k]).reshape((3, 3)) for k in range(3)]  # dR/dtheta_k
    # body angular velocity w_b = T(theta) thetadot in closed form; the same as
    # vee(R^T dR/dt) (checked by fns["rom_wb"] in the tests) with a far smaller graph
    w_b = ca.vertcat(
        thd[0] - ca.sin(th[1]) * thd[2],
        ca.cos(th[0]) * thd[1] + ca.sin(th[0]) * ca.cos(th[1]) * thd[2],
        -ca.sin(th[0]) * thd[1] + ca.cos(th[0]) * ca.cos(th[1]) * thd[2],
    )
    Rdot = dR[0] * thd[0] + dR[1] * thd[1] + dR[2] * thd[2]
    Wsk = R.T @ Rdot
    w_b_from_R = ca.vertcat(Wsk[2, 1], Wsk[0, 2], Wsk[1, 0])
    inertia = ca.diag(ca.vertcat(Ixx, Iyy, Izz))
    kinetic = 0.5 * m * ca.dot(pd, pd) + 0.5 * ca.dot(w_b, inertia @ w_b)
    lag = kinetic - m * g * pos[2]
    dL_dqd = ca.gradient(lag, qd)
    M = ca.jacobian(dL_dqd, qd)
    h = ca.jacobian(dL_dqd, q) @ qd - ca.gradient(lag, q)
    dw_dthd = ca.jacobian(w_b, thd)
    I3 = ca.SX.eye(3)

    def point(r_b):
        """world position, dp/dq_d (3x6) of a body-fixed point r_b"""
        J = ca.horzcat(I3, dR[0] @ r_b, dR[1] @ r_b, dR[2] @ r_b)
        return pos + R @ r_b, J

    gen = ca.SX.zeros(6)
    K_c = ca.SX.zeros(6, 6)  # sum J^T df/dp J  (contact stiffness)
    D_c = ca.SX.zeros(6, 6)  # sum J^T df/dv J  (contact damping, friction slope)
    B_c = ca.SX.zeros(6, 8)  # sum J^T df/dz  (the bristles' force on the body)
    Phi_v = ca.SX.zeros(8, 6)  # d(dz/dt)/dqdot_d
    phi_z = []  # d(dz/dt)/dz (diagonal)
    zdot = []
    feet, grfs, contact, taus, thr_pos, thrusts, jp_each, skid_f = [], [], [], [], [], [], [], []
    jac_check = []
    for i in range(4):
        qk = u[leg(U.q, i)]
        qkd = u[leg(U.qd, i)]
        phi, psi, ell = qk[0], qk[1], qk[2]
        thrust = ca.fmin(ca.fmax(u[U.thrust][i], 0), t_max)
        e = _leg_dir(ca, phi, psi)
        # de/dphi, de/dpsi
        e_phi = ca.vertcat(0, ca.cos(phi) * ca.cos(psi), ca.sin(phi) * ca.cos(psi))
        e_psi = ca.vertcat(-ca.cos(psi), -ca.sin(phi) * ca.sin(psi), ca.cos(phi) * ca.sin(psi))
        r_f = hips[i] + ell * e
        r_t = hips[i] + d_t * e
        J_fk = ca.horzcat(ell * e_phi, ell * e_psi, e)
        J_tk = ca.horzcat(d_t * e_phi, d_t * e_psi, ca.SX.zeros(3))
        p_f, J_f = point(r_f)
        v_f = J_f @ qd + R @ (J_fk @ qkd)
        if foot_contact == "bristle":
            f_g, touching, zd, dfdp, dfdv, dfdz, dzd_dz, dzd_dv = _foot_force(ca, p_f, v_f, zb[2 * i : 2 * i + 2], Pv, n_surf)
            B_c[:, 2 * i : 2 * i + 2] = J_f.T @ dfdz
            Phi_v[2 * i, :] = dzd_dv[0] * J_f[0, :]
            Phi_v[2 * i + 1, :] = dzd_dv[1] * J_f[1, :]
        else:
            f_g, touching, dfdp, dfdv = _ground_force(ca, p_f, v_f, Pv, n_surf)
            zd, dzd_dz = ca.SX.zeros(2), ca.SX.zeros(2)
        gen += J_f.T @ f_g
        K_c += J_f.T @ dfdp @ J_f
        D_c += J_f.T @ dfdv @ J_f
        phi_z += [dzd_dz[0], dzd_dz[1]]
        zdot += [zd[0], zd[1]]
        a_sag = ca.vertcat(0, ca.cos(phi), ca.sin(phi))
        t_b = LEG_SIDE[i] * a_sag
        f_t_b = thrust * t_b
        p_t, J_t = point(r_t)
        gen += J_t.T @ (R @ f_t_b)
        tau_r_b = -spin[i] * k_tau * thrust * t_b
        gen[3:6] += dw_dthd.T @ tau_r_b
        J_wk = ca.horzcat(ca.vertcat(1, 0, 0), a_sag, ca.vertcat(0, 0, 0))
        tau = -(J_fk.T @ (R.T @ f_g) + J_tk.T @ f_t_b + J_wk.T @ tau_r_b)
        feet.append(p_f)
        jac_check.append((J_f, ca.jacobian(p_f, q), J_t, ca.jacobian(p_t, q)))
        grfs.append(f_g)
        contact.append(touching)
        taus.append(tau)
        thr_pos.append(p_t)
        thrusts.append(thrust)
        jp_each.append(tau * qkd)
    for j in range(4):
        p_s, J_s = point(skids[j])
        f_s, _, dfdp, dfdv = _ground_force(ca, p_s, J_s @ qd, Pv, n_surf)
        gen += J_s.T @ f_s
        K_c += J_s.T @ dfdp @ J_s
        D_c += J_s.T @ dfdv @ J_s
        skid_f.append(f_s)

    qdd = ca.solve(M, gen - h)
    xdot = ca.vertcat(qd, qdd, *zdot)
    phi_z = ca.vertcat(*phi_z)
    jp = ca.vertcat(*jp_each)
    tau_all, qdot_all, thr = ca.vertcat(*taus), u[U.qd], ca.vertcat(*thrusts)
    act = pm.JointActuatorParams.from_vector(Pv[P.actuator])
    rp = pm.RotorParams(fom, rho, area, Pv[P.drive_eff])
    rows = {
        E.joint_mechanical_positive: pm.joint_mechanical_positive_power_W(tau_all, qdot_all),
        E.joint_net: ca.sum1(jp),
        E.rotor_shaft: pm.rotor_shaft_power_W(thr, rp),
        E.joint_electrical: pm.joint_electrical_power_W(tau_all, qdot_all, pm.leg_lengths_m(u[U.q]), act),
        E.rotor_electrical: pm.rotor_electrical_power_W(thr, rp),
    }
    power = ca.vertcat(*(rows[i] for i in range(E.size)))

    def fun(name, ins, outs, *names):
        outs = [ca.densify(ca.cse(o)) for o in outs]
        return ca.Function(name, ins, outs, *names)

    f_fun = fun("rom_f", [x, u, Pv], [xdot])
    fns = {"rom_f": f_fun}
    fns["rom_mh"] = fun("rom_mh", [x, Pv], [M, h])
    fns["rom_out"] = fun(
        "rom_out",
        [x, u, Pv],
        [
            ca.horzcat(*feet),
            ca.horzcat(*grfs),
            ca.vertcat(*contact),
            ca.vertcat(*taus),
            power,
            ca.horzcat(*thr_pos),
            ca.horzcat(*skid_f),
            ca.horzcat(*[pos + R @ hp for hp in hips]),
            jp,
            ca.vertcat(*thrusts),
            qdd,
        ],
        ["x", "u", "p"],
        ["foot", "grf", "contact", "tau", "power", "thruster", "skid", "hip", "jp", "thrust", "qdd"],
    )
    fns["rom_W"] = fun("rom_W", [x, u, Pv], [M, K_c, D_c, B_c, Phi_v, phi_z])
    fns["rom_wb"] = ca.Function("rom_wb", [x], [w_b, w_b_from_R])  # symbolic only (tests)
    # analytic point Jacobians [I, dR/dtheta_k r] against ca.jacobian (symbolic only, tests)
    fns["rom_jcheck"] = ca.Function(
        "rom_jcheck", [x, u, Pv], [ca.vertcat(*[a for a, _, c, _ in jac_check], *[c for _, _, c, _ in jac_check]),
                                   ca.vertcat(*[b for _, b, _, _ in jac_check], *[d for _, _, _, d in jac_check])]
    )

    # one integration step
    if integrator == "rk4":
        k1 = xdot
        k2 = f_fun(x + dt / 2 * k1, u, Pv)
        k3 = f_fun(x + dt / 2 * k2, u, Pv)
        k4 = f_fun(x + dt * k3, u, Pv)
        x_new = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    else:
        # ROS2 as a W-method: J ~ [[0, I, 0], [M^-1 K_c, M^-1 D_c, M^-1 B_c], [0, Phi_v, diag(phi_z)]]
        # (the contact terms, the stiff part).  (I - gamma dt J) k = r eliminates to one 6x6 solve:
        #   k_z = D_z (r_z + gamma dt Phi_v k_v),  D_z = diag(1 / (1 - gamma dt phi_z)),
        #   (M - gamma dt D_c - (gamma dt)^2 (K_c + B_c D_z Phi_v)) k_v = M r_v + gamma dt (K_c r_q + B_c D_z r_z),
        #   k_q = r_q + gamma dt k_v.

        def w_solver(gam):
            hd = gam * dt
            Dz = 1.0 / (1.0 - hd * phi_z)
            S = M - hd * D_c - hd**2 * (K_c + B_c @ ca.diag(Dz) @ Phi_v)

            def wsolve(r):
                rq, rv, rz = r[X.q], r[X.qd], r[X.bristle]
                kv = ca.solve(S, M @ rv + hd * (K_c @ rq + B_c @ (Dz * rz)))
                return ca.vertcat(rq + hd * kv, kv, Dz * (rz + hd * (Phi_v @ kv)))

            return wsolve

        if integrator == "ros2":
            wsolve = w_solver(1.0 + 1.0 / math.sqrt(2.0))
            k1 = wsolve(xdot)
            k2 = wsolve(f_fun(x + dt * k1, u, Pv) - 2 * k1)
            x_new = x + dt * (1.5 * k1 + 0.5 * k2)
        else:  # linearly implicit Euler: W k = f(x) with gamma = 1
            x_new = x + dt * w_solver(1.0)(xdot)
    ok = ca.cos(th[1]) > cos_lim
    x_next = ca.if_else(ok, x_new, x)
    step = fun("rom_step", [x, u, Pv], [x_next, power])
    fns["rom_step"] = step

    # compiled chunks with u and p held: x_next and energy over the chunk
    X0 = ca.MX.sym("x", NX)
    U0 = ca.MX.sym("u", NU)
    P0 = ca.MX.sym("p", Pv.shape[0])
    for n in ADV_CHUNKS:
        acc = step.mapaccum(f"rom_acc{n}", n)
        Xs, PW = acc(X0, ca.repmat(U0, 1, n), ca.repmat(P0, 1, n))
        fns[f"rom_adv{n}"] = ca.Function(f"rom_adv{n}", [X0, U0, P0], [Xs[:, n - 1], (PW @ ca.DM.ones(n, 1)) * P0[P.dt]])
    Us = ca.MX.sym("U", NU, SEQ_LEN)
    acc = step.mapaccum("rom_accseq", SEQ_LEN)
    Xs, PW = acc(X0, Us, ca.repmat(P0, 1, SEQ_LEN))
    fns["rom_seq"] = ca.Function("rom_seq", [X0, Us, P0], [Xs, PW])

    # closed-loop trot (sim/gait.py), controller every n_ctrl steps (ZOH); z = [x; t]
    from mmplan.sim.gait import N_GAIT_PARAMS, trot_controller_sx

    G = ca.SX.sym("g", N_GAIT_PARAMS)
    t = ca.SX.sym("t")
    u_tr = trot_controller_sx(ca, t, x, G, hips, Pv[P.lmin], Pv[P.lmax])
    fns["rom_trot_u"] = fun("rom_trot_u", [t, x, Pv, G], [u_tr])
    u_fun = fns["rom_trot_u"]
    for n_ctrl in TROT_CTRL_STEPS:
        adv = fns[f"rom_adv{n_ctrl}"]
        zs = ca.MX.sym("z", NX + 1)
        Ps = ca.MX.sym("p", Pv.shape[0])
        Gs = ca.MX.sym("g", N_GAIT_PARAMS)
        u_mx = u_fun(zs[NX], zs[0:NX], Ps, Gs)
        xn, en = adv(zs[0:NX], u_mx, Ps)
        tstep = ca.Function(f"rom_trot_period{n_ctrl}", [zs, Ps, Gs], [ca.vertcat(xn, zs[NX] + n_ctrl * Ps[P.dt]), en])
        Z0 = ca.MX.sym("z", NX + 1)
        G0 = ca.MX.sym("g", N_GAIT_PARAMS)
        acc = tstep.mapaccum(f"rom_acctrot{n_ctrl}", TROT_SEQ)
        Zs, PW = acc(Z0, ca.repmat(P0, 1, TROT_SEQ), ca.repmat(G0, 1, TROT_SEQ))
        fns[f"rom_trot_seq{n_ctrl}"] = ca.Function(f"rom_trot_seq{n_ctrl}", [Z0, P0, G0], [Zs, PW])
    return fns
