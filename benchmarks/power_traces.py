"""Joint and rotor power of the simulation under both power models (the numbers of docs/power_model.md).

    python benchmarks/power_traces.py [trot] [mission]

Runs (1) the calibration trot of sim/gait.py and (2) the tracking stack (walking controller with the RG,
transformations, flight controller; the reference Python loop, one control period at a time, so that
every period can be sampled) on a short walk-fly-walk mission on flat ground.  It samples tau, qdot,
l and thrust at every control step, evaluates both power models of sim/power_model.py on the samples
and checks the result against the energies the compiled ROM integrates itself (sim.rom_params.E
columns).  Prints power per phase, copper losses, cost of transport, and how often the actuator
class (XM430-W350) would exceed its speed, torque or 12 V.  Takes a few minutes (the Python loop).
"""

import math
import sys
import time

import numpy as np

from mmplan.config_model import ModelConfig
from mmplan.config_power import PowerModelConfig
from mmplan.config_sim import SimulationConfig
from mmplan.sim import power_model as pm
from mmplan.sim import state_machine as smod
from mmplan.sim.rom import ReducedOrderModel
from mmplan.sim.rom_params import E
from mmplan.sim.state_machine import waypoints_from_records
from mmplan.sim.tracking import track_path

MODEL = ModelConfig()
ELEC = PowerModelConfig()
MECH = PowerModelConfig(kind="mechanical")
ACT = pm.joint_params(ELEC.joint, MODEL)
W = MODEL.mass_kg * MODEL.gravity_mps2


def powers(tau, qdot, ell, thrust):
    return {
        "joint_mech_W": pm.joint_power_W(tau, qdot, ell, MECH, MODEL),
        "joint_elec_W": pm.joint_power_W(tau, qdot, ell, ELEC, MODEL),
        "joint_copper_W": pm.joint_copper_loss_each_W(tau, ell, ACT).sum(axis=-1),
        "knee_copper_W": pm.joint_copper_loss_each_W(tau, ell, ACT)[..., 2::3].sum(axis=-1),
        "rotor_shaft_W": pm.rotor_power_W(thrust, MECH, MODEL),
        "rotor_elec_W": pm.rotor_power_W(thrust, ELEC, MODEL),
    }


def speed_check(name, tau, qdot, ell):
    # output angular speed of each actuator (knee: ldot / r(l)) and the voltage k_e N omega + i R it needs
    lever = np.sqrt(pm.knee_lever_sq_m2(ell, ACT.thigh_m, ACT.shank_m))
    omega = qdot.copy()
    omega[:, 2::3] = qdot[:, 2::3] / np.maximum(lever, 1e-6)
    tau_out = tau.copy()
    tau_out[:, 2::3] = tau[:, 2::3] * lever
    k = ACT.torque_constant_Nm_per_A * ACT.gear_ratio
    volt = k * np.abs(omega) + np.abs(tau_out) / (k * ACT.gear_efficiency) * ACT.winding_resistance_ohm
    print(f"  {name}: |omega| p99 hips {np.percentile(np.abs(np.delete(omega, np.s_[2::3], axis=1)), 99):.2f} rad/s, "
          f"knee {np.percentile(np.abs(omega[:, 2::3]), 99):.2f} rad/s (XM430-W350 no-load 4.82 rad/s at 12 V); "
          f"|tau_out| p99 {np.percentile(np.abs(tau_out), 99):.2f} N m (stall 4.1); joint-samples needing > 12 V: "
          f"{100 * np.mean(volt > 12.0):.2f} %")


def trot():
    rom = ReducedOrderModel(MODEL, power_model=ELEC)
    g = MODEL.gait
    start = g.settle_s + g.ramp_s + 2 * g.period_s
    x0 = rom.standing_state(g.body_height_m)[0]
    ro = rom.trot_rollout(x0, g, start + g.measure_s)
    k0 = int(np.searchsorted(ro.t_s, start - 1e-9))
    rows = []
    for k in range(k0, len(ro.t_s) - 1):
        u = rom.trot_input(ro.t_s[k], ro.x[k], g)
        out = rom.outputs(ro.x[k], u)
        rows.append((out["joint_torque_Nm"], u[12:24], u[0:12][2::3], out["thrust_N"]))
    tau, qdot, ell, thr = (np.array(c) for c in zip(*rows))
    p = powers(tau, qdot, ell, thr)
    dt_w = ro.t_s[-1] - ro.t_s[k0]
    dist = float(np.hypot(*(ro.x[-1, 0:2] - ro.x[k0, 0:2])))
    v = dist / dt_w
    rom_mech = ro.energy_J[k0:, E.joint_mechanical_positive].sum() / dt_w
    rom_elec = ro.energy_J[k0:, E.joint_electrical].sum() / dt_w
    rom_copper = rom_elec - rom_mech / ACT.gear_efficiency - ACT.regeneration_efficiency * ACT.gear_efficiency * (
        ro.energy_J[k0:, E.joint_net].sum() / dt_w - rom_mech)
    print(f"trot (sim/gait.py, {g.speed_mps} m/s cmd): window {dt_w:.2f} s, {dist:.3f} m, v = {v:.3f} m/s")
    print(f"  ROM-integrated joint power: mechanical {rom_mech:.3f} W (sampled {p['joint_mech_W'].mean():.3f} W), "
          f"electrical {rom_elec:.3f} W (sampled {p['joint_elec_W'].mean():.3f} W), of which copper {rom_copper:.3f} W")
    print(f"  ROM-integrated CoT P/(m g v): electrical {rom_elec / (W * v):.3f}, mechanical {rom_mech / (W * v):.3f}; "
          f"J/m electrical {rom_elec / v:.2f}, mechanical {rom_mech / v:.2f}; samples at the control instants:")
    for key, val in p.items():
        print(f"  {key:15s} mean {val.mean():8.3f} W")
    pe = p["joint_elec_W"].mean()
    print(f"  electrical CoT P/(m g v) = {pe / (W * v):.3f}; mechanical CoT {p['joint_mech_W'].mean() / (W * v):.3f}; "
          f"J/m elec {pe / v:.2f}, mech {p['joint_mech_W'].mean() / v:.2f}")
    print(f"  |tau_l| mean {np.abs(tau[:, 2::3]).mean():.2f} N, max {np.abs(tau[:, 2::3]).max():.2f} N; "
          f"|tau_phi,psi| mean {np.abs(np.delete(tau, np.s_[2::3], axis=1)).mean():.3f} N m")
    speed_check("gait.py trot", tau, qdot, ell)
    # standing (before the gait starts: first settle_s)
    x, u = rom.standing_state(g.body_height_m)
    x = rom.advance(x, u, int(round(1.0 / rom.dt)))
    out = rom.outputs(x, u)
    ps = powers(out["joint_torque_Nm"], u[12:24], u[0:12][2::3], out["thrust_N"])
    print(f"standing (1 s settled): leg forces {np.round(out['joint_torque_Nm'][2::3], 2)} N, "
          f"joint electrical {float(ps['joint_elec_W']):.2f} W (copper {float(ps['joint_copper_W']):.2f} W)")


def mission():
    sim = SimulationConfig()
    rom = ReducedOrderModel(MODEL, surfaces=((0.0, (-math.inf, -math.inf, math.inf, math.inf)),), power_model=ELEC)
    rec = []
    phase_now = {"p": None}
    orig_step = smod.StateMachine.step

    def step(self, t, x, outputs):
        so = orig_step(self, t, x, outputs)
        phase_now["p"] = so.phase.value
        return so

    smod.StateMachine.step = step  # this script only: the phase of every sampled period
    orig_adv = rom.advance_with_energy

    def adv(x, u, n):
        if sys._getframe(1).f_code.co_name != "track_path":  # the RG's one-period predictions
            return orig_adv(x, u, n)
        out = rom.outputs(x, u)
        xn, e = orig_adv(x, u, n)
        rec.append((phase_now["p"], out["joint_torque_Nm"], np.asarray(u)[12:24].copy(), np.asarray(u)[0:12][2::3].copy(),
                    out["thrust_N"], e.copy(), x[0:3].copy()))
        return xn, e

    rom.advance_with_energy = adv
    wps = waypoints_from_records(
        [
            {"position": [0.0, 0.0, 0.0], "yaw": 0.0, "mode": "walk"},
            {"position": [3.0, 0.0, 0.0], "yaw": 0.0, "mode": "walk"},
            {"position": [6.0, 0.0, 1.0], "yaw": 0.0, "mode": "fly"},
            {"position": [9.0, 0.0, 0.0], "yaw": 0.0, "mode": "walk"},
            {"position": [9.5, 0.0, 0.0], "yaw": 0.0, "mode": "walk"},
        ]
    )
    t0 = time.perf_counter()
    record, sm = track_path(rom, sim, wps, progress=False, compiled=False)
    wall = time.perf_counter() - t0
    dt = 1.0 / sim.control_rate_Hz
    phases = np.array([r[0] for r in rec])
    tau, qdot, ell, thr, e, pos = (np.array([r[i] for r in rec]) for i in range(1, 7))
    p = powers(tau, qdot, ell, thr)
    print(f"mission walk 3 m, fly to (9, 0), walk 0.5 m: done {record.stats.done}, {len(rec) * dt:.1f} s simulated in {wall:.0f} s wall")
    print(f"  ROM-integrated: mechanical {e[:, [E.joint_mechanical_positive, E.rotor_shaft]].sum():.1f} J (sampled "
          f"{(p['joint_mech_W'] + p['rotor_shaft_W']).sum() * dt:.1f} J), electrical "
          f"{e[:, [E.joint_electrical, E.rotor_electrical]].sum():.1f} J (sampled {(p['joint_elec_W'] + p['rotor_elec_W']).sum() * dt:.1f} J); "
          f"the tracker's own total ({rom.power_model.kind}) {record.stats.energy_J:.1f} J")
    # per phase: the energies the ROM integrates (every integration step; samples taken at the start of a
    # control period, where the new joint references load the springs hardest, overstate the tau^2 losses);
    # copper = electrical - positive work / eta_g - eta_r eta_g (negative work), exact from the columns
    jm_c, je_c, rs_c, re_c = (e[:, c] for c in (E.joint_mechanical_positive, E.joint_electrical, E.rotor_shaft, E.rotor_electrical))
    cu_c = je_c - jm_c / ACT.gear_efficiency - ACT.regeneration_efficiency * ACT.gear_efficiency * (e[:, E.joint_net] - jm_c)
    print(f"  {'phase':10s} {'t_s':>6s} {'dist_m':>7s} {'mech_J':>9s} {'elec_J':>9s} {'jmech_J':>8s} {'jelec_J':>8s} {'copper_J':>9s} {'rot_sh_J':>9s} {'rot_el_J':>9s}")
    for ph in dict.fromkeys(phases):
        m = phases == ph
        seg = np.nonzero(m)[0]
        steps = np.linalg.norm(np.diff(pos[seg, 0:2], axis=0), axis=1)
        d = float(np.sum(steps[np.diff(seg) == 1])) if len(seg) > 1 else 0.0  # contiguous samples only
        jm, je, rs, re_ = (float(c[m].sum()) for c in (jm_c, je_c, rs_c, re_c))
        cu = float(cu_c[m].sum())
        print(f"  {ph:10s} {m.sum() * dt:6.2f} {d:7.2f} {jm + rs:9.1f} {je + re_:9.1f} {jm:8.2f} {je:8.2f} {cu:9.2f} {rs:9.1f} {re_:9.1f}")
    walk = phases == "walk"
    # steady walking: periods with forward speed within 10% of the command
    v_cmd = MODEL.gait.speed_mps
    vel = np.r_[0.0, np.linalg.norm(np.diff(pos[:, 0:2], axis=0), axis=1) / dt]
    steady = walk & (np.abs(vel - v_cmd) < 0.1 * v_cmd)
    v = vel[steady].mean()
    for name, col in (("mechanical", jm_c), ("electrical", je_c)):
        pw = col[steady].sum() / (steady.sum() * dt)
        print(f"  steady walk ({steady.sum() * dt:.1f} s at {v:.3f} m/s) {name}: {pw:.2f} W, {pw / v:.2f} J/m, CoT {pw / (W * v):.3f}")
    speed_check("tracking walk", tau[walk], qdot[walk], ell[walk])
    fly = phases == "fly"
    print(f"  fly phase mean rotor electrical {re_c[fly].sum() / (fly.sum() * dt):.1f} W, joint electrical {je_c[fly].sum() / (fly.sum() * dt):.2f} W "
          f"(copper {cu_c[fly].sum() / (fly.sum() * dt):.2f} W; sampled, hip frontal only: "
          f"{pm.joint_copper_loss_each_W(tau, ell, ACT)[fly][:, 0::3].sum(axis=1).mean():.2f} W)")


if __name__ == "__main__":
    which = sys.argv[1:] or ["trot", "mission"]
    if "trot" in which:
        trot()
    if "mission" in which:
        mission()
