"""Walking: a trot gait driven by a unicycle-style waypoint controller, stance legs through the RG.

Paper section III-A: "Given a waypoint, the robot will turn to face the
target waypoint and walk forward until it reaches the destination", the
gait being a simple trot.  On the massless-leg ROM the body is moved only by
where the legs put the feet:

* the unicycle command (forward speed, yaw rate) gives a desired planar
  velocity ``v_des`` and heading; the body height is held above the surface
  under it, roll = pitch = 0;
* each stance foot is anchored in the world; all feet are referenced to the
  *applied* planar pose (x, y, yaw) -- stance feet at their anchors, swing
  feet on a cycloid from lift-off to a Raibert touchdown point (zero
  velocity over the ground at both ends) -- and inverse kinematics gives
  q_k; q̇_k is the difference over the control period.  With the stiff
  Stribeck friction of the ROM the body velocity locks to the sweep of the
  stance feet, so the applied pose is, in effect, a body-pose servo;
* stance legs are loaded / unloaded over ``LOAD_RAMP`` of the cycle around
  touchdown and lift-off (rate-limited leg lengths: a step in l kicks through
  the ground damper).

Reference governor (paper eqs. 4-6, ``sim.rg``).  The governed reference
``x_w`` is the stance legs' planar sweep rate (v_x, v_y, ω_z): the applied pose
advances by ``dt·x_w`` and q_k of every stance leg follows from it, so the RG
acts on the applied reference to q_k through three rigid-body-consistent
parameters; ``x_r`` is the unicycle's (velocity, yaw rate), whose turn command
is a yaw-rate step (the unicycle turns at its rate limit) that would slide the
stance feet.  P = diag(1, 1, r²) with r the hips' radius, so a yaw rate counts
as the foot speed it causes.  The constraint ``h_r(q_d, q̇_d, x_w)`` is the
friction pyramid (μ_rg f_z ± f_x, μ_rg f_z ± f_y, f_z; μ_rg = ``mu_safety``·μ)
of every loaded stance foot's contact force one control period ahead,
predicted by the ROM itself (``rom.advance`` from the current state with the
candidate q_k, q̇_k, then ``rom.outputs``); its Jacobian by forward
differences.  When applying ``x_r`` now is predicted feasible it passes
unchanged; otherwise the RG step of eqs. 4-6 runs.

Touchdown (``simulation.walk.touchdown``).  "clearance": the swing ends
``TOUCHDOWN_CLEARANCE_M`` above the surface and the load ramp lowers the foot
from there; a foot arriving at the swing's descent speed (about 0.2 m/s)
kicked its neighbours through the ground damper into sliding, which no choice
of sweep rate can prevent.  Still, the foot lands at 0.1-0.15 m/s: the load
ramp's 0.075 m/s, plus the body sinking onto it as the other pair unloads (the
damper's k_d·ż is a 13 N step, and with the feet held by static friction the
body's roll and pitch kick load the stance feet sideways).  "soft": the swing's
motion ends ``touchdown_lead_s`` early, ``touchdown_clearance_m`` above the
surface; from there a landing leg lowers its foot at
``touchdown_speed_mps + SOFT_APPROACH_GAIN_PER_S · h`` (h: the foot's measured
height above its surface, from the actual body pose, so the body's attitude
does not decide the contact speed); once it touches, its load rate rises at
``SOFT_LOAD_ACCEL_MPS2`` to the ramp's; the unloading pair starts shedding
its load when the other pair begins to land, but holds it until every landing
foot touches (the body then does not sink onto the landing feet) and then
sheds it at a rate rising as the landing legs' does
(``sim.control_compiled.walk_period_sx`` mirrors all of it).  A stop lets every landing finish
under these rules before the gait ends.

Balance ("soft" touchdown, ``balance_gain_per_s``).  In a two-foot stance no leg force acts about
the line through the stance feet: the body is an inverted pendulum about it (time constant
sqrt(I / (m g H)), about 0.2 s), tipped by the sweep's accelerations, and on the bristle feet it
rocked 2-7 mrad from step to step; a landing foot on the raised side then touched 30-40 ms after
its partner and the handover left the mu_c 0.2 pyramid.  The nominal sweep gains
``balance_gain_per_s`` times the COM's horizontal offset over the feet that the body's roll and
pitch make (H (pitch, -roll), turned to the world): sweeping the body toward where it leans
puts a ground force under it that rights it.

Readings and limits found in development (kept in the code as choices):
governing each stance joint separately made the feet fight each other
(inconsistent sweeps); governing the pose (position, heading) instead of its
rate made any lag of x_w read as an impossible jump and let the RG twist the
trotting diagonal off balance; an RG free to lengthen legs buys friction
capacity by pushing down and launches the body.  Hence the planar sweep rate.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable, Optional, Sequence

import numpy as np

from mmplan.config_sim import SimulationConfig
from mmplan.errors import ModelError
from mmplan.sim.frames import Surface, rot_z, surface_height_m, wrap_angle
from mmplan.sim.rg import ReferenceGovernor, RGGains, pyramid_faces
from mmplan.sim.rom_codegen import Buffered
from mmplan.sim.rom_params import U

N_LEGS = 4
PAIR_A = (0, 3)  # FL, HR
PAIR_B = (1, 2)  # FR, HL
DUTY = 0.6  # stance fraction of the trot (> 0.5: short four-foot support phases)
V_W_MAX = 0.3  # m/s, the RG's applied sweep velocity never leaves the nominal by more than this
# -, by the feet's contact (model.ground.foot_contact): the RG's applied sweep changes by at most
# this x mu_rg g per second.  On the bristles at 1 (all of it) the body rocked on its held feet as
# the sweep stopped after a 0.2 m/s + 0.3 rad/s step on mu_c 0.2 (one foot unloaded) and a foot slid
# at 0.03 m/s; 0.6 leaves room for the rocking (0.5 and 0.55 held the step grid too, 0.7 did not).
# The regularised feet slide the rocking off instead, and there 0.6 made the sweep lag: env_d read
# 28 violations and 0.094 m/s of slip against 0 and 0.014 at 1 (docs/simulation.md, "Static friction")
SWEEP_ACCEL_FRAC = {"bristle": 0.6, "regularised": 1.0}
LOAD_RAMP = 0.1  # fraction of the gait cycle over which a stance leg is loaded / unloaded
# m, the swing ends this far above the surface: a foot arriving with the swing's descent speed
# kicks through the ground damper (k_d·ż) into its neighbours' friction; the load ramp is slower
TOUCHDOWN_CLEARANCE_M = 0.002
# 1/s, "soft" touchdown: a landing foot h above its surface descends at touchdown_speed_mps + this
# · h (exponentially onto the ground: from 1 mm about 20 ms); 50 and 200 landed as softly but left
# the mu_c = 0.2 pyramid more often (docs/simulation.md, "Static friction in the tracking run")
SOFT_APPROACH_GAIN_PER_S = 100.0
# m/s^2, "soft" touchdown: a touching landing leg's load rate rises at this to the ramp's (from
# touchdown_speed_mps to 0.075 m/s in 11 ms: the damper's k_d·(rate) grows at 500 N/s, k_p·rate at 600)
SOFT_LOAD_ACCEL_MPS2 = 5.0


@dataclass
class LegState:
    stance: bool = True
    anchor_W: np.ndarray = field(default_factory=lambda: np.zeros(3))  # m, stance foot point on the ground
    liftoff_W: np.ndarray = field(default_factory=lambda: np.zeros(3))  # m, where the swing started
    touchdown_W: np.ndarray = field(default_factory=lambda: np.zeros(3))  # m, swing target
    swing_t0_s: float = 0.0


@dataclass(frozen=True)
class WalkCommand:
    v_mps: float  # forward speed in the heading frame
    yaw_rate_radps: float
    reached: bool  # the target is within tolerance


@dataclass(frozen=True)
class Period:
    """One control period as the compiled lookahead ran it (``sim.control_compiled``)."""

    u: np.ndarray  # (28,) ROM input
    x_next: np.ndarray  # (12,) state at the period's end
    energy_J: np.ndarray  # (5,) columns sim.rom_params.E
    sample: np.ndarray  # (SAMPLE.size,) outputs at the period's end


@dataclass
class WalkStepInfo:
    rg_active: bool = False  # the RG changed the reference this step
    rg_min_h: float = np.inf  # N, min demanded-force pyramid margin of the applied reference
    rg_min_h_nominal: float = np.inf  # N, same for the nominal reference x_r
    stance: np.ndarray = field(default_factory=lambda: np.ones(N_LEGS, dtype=bool))
    period: Optional[Period] = None  # compiled controller: the period with the applied reference, already run


def unicycle_command(
    p_xy: np.ndarray,
    yaw: float,
    target_xy: np.ndarray,
    speed_mps: float,
    yaw_rate_max: float,
    heading_kp: float,
    turn_in_place_rad: float,
    tolerance_m: float,
    stop_at_target: bool,
    decel_mps2: float,
    walking_yaw_rate_max: float = math.inf,
) -> WalkCommand:
    """Turn to face the target, then walk forward (slowing to stop at a final target).  The turn
    rate is capped at ``yaw_rate_max`` in place and also at ``walking_yaw_rate_max`` while walking
    forward (the friction gait's turn rate for the surface under the feet)."""
    d = np.asarray(target_xy, float) - np.asarray(p_xy, float)
    dist = float(np.hypot(d[0], d[1]))
    if dist <= tolerance_m:
        return WalkCommand(0.0, 0.0, True)
    err = wrap_angle(float(np.arctan2(d[1], d[0])) - yaw)
    if abs(err) > turn_in_place_rad:
        return WalkCommand(0.0, float(np.clip(heading_kp * err, -yaw_rate_max, yaw_rate_max)), False)
    w_max = min(yaw_rate_max, walking_yaw_rate_max)
    w = float(np.clip(heading_kp * err, -w_max, w_max))
    v = speed_mps * max(0.0, np.cos(err))
    if stop_at_target:
        v = min(v, float(np.sqrt(2.0 * decel_mps2 * max(dist - 0.5 * tolerance_m, 0.0))))
    return WalkCommand(v, w, False)


def lean_offset_m(x: np.ndarray, surface_z_m: float) -> np.ndarray:
    """The horizontal offset (world xy, m) of the body's COM over its feet that the body's roll and
    pitch make: H (pitch, -roll) turned by the yaw, H the COM's height above the surface (small
    angles; module doc, "Balance")."""
    h_m = float(x[2]) - surface_z_m
    lean_B = h_m * np.array([x[4], -x[3]])
    return rot_z(float(x[5]))[:2, :2] @ lean_B


def cycloid(s: float) -> tuple[float, float]:
    """Position fraction and its derivative (per unit s) of a cycloid, zero slope at both ends."""
    s = min(max(s, 0.0), 1.0)
    return s - np.sin(2 * np.pi * s) / (2 * np.pi), 1.0 - np.cos(2 * np.pi * s)


class WalkController:
    """Trot + unicycle controller producing the joint references q_k, q̇_k for the ROM."""

    def __init__(self, rom, cfg: SimulationConfig, surfaces: Sequence[Surface], dt_s: float, compiled: bool = True):
        """``compiled``: the lookahead (and the period itself) in generated C, the RG's Jacobian by
        automatic differentiation; False: the reference Python path (numpy inverse kinematics,
        ``rom.advance`` per evaluation, forward-difference Jacobian), kept as a cross-check."""
        self.rom = rom
        self.compiled = bool(compiled)
        self.cfg = cfg
        self.wc = cfg.walk
        self.surfaces = tuple(surfaces)
        self.dt = float(dt_s)
        ground = rom.cfg.ground
        self.k_p = float(ground.k_p_N_per_m)
        self.k_d = float(ground.k_d_N_s_per_m)
        self.sweep_accel_frac = SWEEP_ACCEL_FRAC[ground.foot_contact]
        # the RG's pyramid: simulation.rg.mu for every foot if given, else each foot's surface's mu_c
        # (rom.friction_under), times mu_safety
        self.mu_safety = float(cfg.rg.mu_safety)
        self.mu_rg_fixed = float(cfg.rg.mu) * self.mu_safety if cfg.rg.mu is not None else 0.0
        self.n_sub = max(1, int(round(self.dt / rom.dt)))
        if self.compiled:
            from mmplan.sim.control_compiled import control_functions

            fns = control_functions(rom.n_surf, rom.cfg.integrator, rom.cfg.ground.foot_contact, self.n_sub)
            self._walk_fn, self._walk_jac_fn = Buffered(fns["ctl_walk"]), Buffered(fns["ctl_walk_j"])
        self.evaluate_nominal = False  # also predict the nominal reference's margins when the RG is off (diagnostics)
        self.mass = float(rom.mass_kg)
        self.g = float(rom.gravity_mps2)
        self.h_stand = float(self.wc.stand_height_m or rom.cfg.stand_leg_length_m)
        self.period = float(self.wc.gait_period_s)
        self.t_swing = (1.0 - DUTY) * self.period
        self.t_stance = DUTY * self.period
        self.soft = self.wc.touchdown == "soft"
        # "soft": the swing's motion ends lead_s before its phase does; the leg lands in that time
        self.lead_s = float(self.wc.touchdown_lead_s) if self.soft else 0.0
        if self.lead_s >= 0.5 * self.t_swing:
            raise ModelError(
                f"simulation.walk.touchdown_lead_s = {self.lead_s:g} s: must be below half the swing, {0.5 * self.t_swing:g} s "
                f"((1 - {DUTY}) x gait_period_s / 2)"
            )
        self.clearance_m = float(self.wc.touchdown_clearance_m) if self.soft else TOUCHDOWN_CLEARANCE_M
        self.balance_gain = float(self.wc.balance_gain_per_s) if self.soft else 0.0
        # P = diag(1, 1, r²): a yaw rate counts as the foot speed it causes at the hips' radius r
        r_hip_m = float(np.max(np.linalg.norm(rom.hips_body[:, :2], axis=1)))
        self.rg_scale = np.array([1.0, 1.0, r_hip_m])
        self.rg = (
            ReferenceGovernor(
                RGGains(
                    cfg.rg.alpha_r,
                    cfg.rg.alpha_t,
                    cfg.rg.alpha_n,
                    feasibility_tol=cfg.rg.feasibility_tol,
                    restore_normal=cfg.rg.normal_step == "gauss_newton",
                ),
                p_diag=self.rg_scale**2,
            )
            if cfg.rg.enabled
            else None
        )
        self.legs = [LegState() for _ in range(N_LEGS)]
        self.q_applied = np.zeros(12)
        self.p_des = np.zeros(3)
        self.pose_w = np.zeros(3)
        self.v_w = np.zeros(3)
        self.yaw_des = 0.0
        self.v_des_W = np.zeros(2)
        self.v_cmd = 0.0
        self.gait_on = False
        self.gait_t0 = 0.0
        self.stop_requested = True

    # ------------------------------------------------------------------ setup
    def surface_z(self, x: float, y: float, z_hint: float) -> float:
        z = surface_height_m(self.surfaces, x, y, z_hint + 0.05)
        if not np.isfinite(z):
            z = surface_height_m(self.surfaces, x, y)
        return z if np.isfinite(z) else 0.0

    def reset(self, t_s: float, x: np.ndarray, q_k: np.ndarray) -> None:
        """Take over standing: anchor every foot where it is, desired pose = current pose."""
        self.q_applied = np.asarray(q_k, float).copy()
        feet = self.rom.foot_from_joints(x, self.q_applied)
        for i, leg in enumerate(self.legs):
            leg.stance = True
            leg.anchor_W = feet[i].copy()
            leg.anchor_W[2] = self.surface_z(feet[i][0], feet[i][1], feet[i][2])
        zs = self.surface_z(x[0], x[1], float(np.min(feet[:, 2])))
        self.p_des = np.array([x[0], x[1], zs + self.h_stand])
        self.yaw_des = float(x[5])
        self.v_des_W = np.zeros(2)
        self.v_cmd = 0.0
        self.gait_on = False
        self.stop_requested = True
        self.pen_leg = np.full(N_LEGS, self._pen_nominal(N_LEGS))
        # "soft" touchdown: legs landing (in stance, load not yet ramping at full rate) and each leg's
        # load rate (m/s; the ramp's for every other leg)
        self.landing = np.zeros(N_LEGS, dtype=bool)
        self.load_rate_mps = np.full(N_LEGS, self._ramp_rate_mps())
        self.unload_rate_mps = np.zeros(N_LEGS)
        self.pose_w = np.array([x[0], x[1], x[5]], dtype=float)  # applied planar pose
        self.v_w = np.zeros(3)  # applied (RG) sweep rate (m/s, m/s, rad/s), world

    def start_gait(self, t_s: float) -> None:
        if not self.gait_on:
            self.gait_on = True
            self.stop_requested = False
            # phase DUTY: pair A starts its swing now, pair B stays in stance
            self.gait_t0 = t_s - DUTY * self.period

    def request_stop(self) -> None:
        self.stop_requested = True

    @property
    def standing(self) -> bool:
        return all(leg.stance for leg in self.legs) and (self.stop_requested or not self.gait_on)

    # ------------------------------------------------------------------ compiled blocks
    def block_ready(self) -> bool:
        """The compiled walking block can run this controller (gait on, no stop, no diagnostics)."""
        return self.compiled and self.gait_on and not self.stop_requested and not self.evaluate_nominal

    def pack_state(self) -> np.ndarray:
        """The controller's state as the compiled walking block carries it (``sim.control_compiled.WALK``)."""
        from mmplan.sim.control_compiled import WALK

        S = np.zeros(WALK.size)
        S[WALK.stance] = [float(leg.stance) for leg in self.legs]
        S[WALK.anchor] = np.concatenate([leg.anchor_W for leg in self.legs])
        S[WALK.liftoff] = np.concatenate([leg.liftoff_W for leg in self.legs])
        S[WALK.touchdown] = np.concatenate([leg.touchdown_W for leg in self.legs])
        S[WALK.swing_t0] = [leg.swing_t0_s for leg in self.legs]
        S[WALK.pen], S[WALK.q], S[WALK.p_des] = self.pen_leg, self.q_applied, self.p_des
        S[WALK.pose], S[WALK.v_w], S[WALK.yaw_des] = self.pose_w, self.v_w, self.yaw_des
        S[WALK.v_des], S[WALK.v_cmd] = self.v_des_W, self.v_cmd
        S[WALK.landing], S[WALK.load_rate], S[WALK.unload_rate] = self.landing, self.load_rate_mps, self.unload_rate_mps
        return S

    def unpack_state(self, S: np.ndarray) -> None:
        from mmplan.sim.control_compiled import WALK

        for i, leg in enumerate(self.legs):
            leg.stance = bool(S[WALK.stance][i] > 0.5)
            leg.anchor_W = S[WALK.anchor][3 * i : 3 * i + 3].copy()
            leg.liftoff_W = S[WALK.liftoff][3 * i : 3 * i + 3].copy()
            leg.touchdown_W = S[WALK.touchdown][3 * i : 3 * i + 3].copy()
            leg.swing_t0_s = float(S[WALK.swing_t0][i])
        self.pen_leg, self.q_applied, self.p_des = S[WALK.pen].copy(), S[WALK.q].copy(), S[WALK.p_des].copy()
        self.pose_w, self.v_w, self.yaw_des = S[WALK.pose].copy(), S[WALK.v_w].copy(), float(S[WALK.yaw_des])
        self.v_des_W, self.v_cmd = S[WALK.v_des].copy(), float(S[WALK.v_cmd])
        self.landing = S[WALK.landing] > 0.5
        self.load_rate_mps, self.unload_rate_mps = S[WALK.load_rate].copy(), S[WALK.unload_rate].copy()

    def nominal_gait(self, x: np.ndarray) -> tuple[float, float]:
        """The trot's commanded speed and its turn rate while walking: ``model.gait.speed_mps`` and
        ``simulation.walk.yaw_rate_max_radps``, or less where ``simulation.walk.friction_gait`` holds
        only a slower or less turning trot on the slowest surface under the stance feet (a surface
        below every row: the first row's, the slowest there is)."""
        anchors = np.array([leg.anchor_W for leg in self.legs if leg.stance]).reshape(-1, 3)
        if len(anchors) == 0:
            anchors = np.array([[x[0], x[1], self.p_des[2] - self.h_stand]])
        mu = float(np.min(self.rom.friction_under(anchors)[1]))
        row = self.wc.gait_at(mu) or self.wc.friction_gait[0]
        return min(float(self.rom.cfg.gait.speed_mps), row.speed_mps), min(self.wc.yaw_rate_max_radps, row.yaw_rate_radps)

    def block_params(self, target_xy: np.ndarray, final: bool, tolerance_m: float) -> np.ndarray:
        """Constants of the compiled walking block for walking to ``target_xy`` (``WP``); the block
        picks the speed and turn rate of each period as ``nominal_gait`` does, from ``friction_gait``."""
        from mmplan.sim.control_compiled import MAX_GAIT_ROWS, WP

        wc = self.wc
        W = np.zeros(WP.size)
        W[WP.gait_t0], W[WP.period], W[WP.t_swing], W[WP.t_stance] = self.gait_t0, self.period, self.t_swing, self.t_stance
        W[WP.ramp_s], W[WP.mg_over_kp], W[WP.dt], W[WP.accel] = LOAD_RAMP * self.period, self._pen_nominal(1), self.dt, wc.accel_mps2
        W[WP.h_stand], W[WP.step_h], W[WP.raibert], W[WP.mu_rg] = self.h_stand, wc.step_height_m, wc.raibert_k, self.mu_rg_fixed
        W[WP.mu_safety] = self.mu_safety
        W[WP.contact_N], W[WP.rg_on] = self.cfg.contact_force_N, float(self.rg is not None)
        W[WP.target], W[WP.final], W[WP.tol] = target_xy, float(final), tolerance_m
        W[WP.speed], W[WP.w_max], W[WP.heading_kp], W[WP.turn_in_place] = self.rom.cfg.gait.speed_mps, wc.yaw_rate_max_radps, wc.heading_kp, wc.turn_in_place_rad
        rows = wc.friction_gait
        if len(rows) > MAX_GAIT_ROWS:
            raise ModelError(f"simulation.walk.friction_gait has {len(rows)} rows, the compiled walking block carries {MAX_GAIT_ROWS}")
        W[WP.gait_mu.start : WP.gait_mu.start + len(rows)] = [r.mu_kinetic for r in rows]
        W[WP.gait_speed.start : WP.gait_speed.start + len(rows)] = [r.speed_mps for r in rows]
        W[WP.gait_yaw.start : WP.gait_yaw.start + len(rows)] = [r.yaw_rate_radps for r in rows]
        W[WP.gait_rows] = len(rows)
        W[WP.soft], W[WP.lead_s], W[WP.clearance], W[WP.td_speed] = float(self.soft), self.lead_s, self.clearance_m, self.wc.touchdown_speed_mps
        W[WP.balance], W[WP.brake] = self.balance_gain, wc.brake_mps2
        return W

    # ------------------------------------------------------------------ gait clock
    def _phase(self, t_s: float, i: int) -> float:
        ph = ((t_s - self.gait_t0) / self.period) % 1.0
        return ph if i in PAIR_A else (ph - 0.5) % 1.0

    def _update_load(self, t_s: float, stance: np.ndarray, touching: np.ndarray) -> None:
        """Per-leg spring compression (m): loaded stance legs share the weight; a leg is
        unloaded over ``LOAD_RAMP`` of the cycle before lift-off and loaded over the same
        time after touchdown (rate-limited, so the leg lengths never step -- a step in l
        kicks through the ground damper).  "soft" touchdown: a landing leg at its own load rate
        (``_update_landing``), and the unloading legs hold while a landing foot has not touched."""
        ramp_s = LOAD_RAMP * self.period
        walking = self.gait_on and not self.stop_requested
        loaded = np.zeros(N_LEGS, dtype=bool)
        for i in range(N_LEGS):
            if not stance[i]:
                continue
            if walking:
                # modulo: a soft landing leg is in stance from 1 - lead_s / period of its phase
                until_lo = ((DUTY - self._phase(t_s, i)) % 1.0) * self.period
                # "soft": the unloading starts when the other pair begins to land (and waits for it to touch)
                loaded[i] = until_lo > ramp_s + self.lead_s
            else:
                loaded[i] = True
        n_loaded = max(int(loaded.sum()), 1)
        target = np.where(loaded, self._pen_nominal(n_loaded), 0.0)
        rate = self._ramp_rate_mps() * self.dt
        down = np.full(N_LEGS, rate)
        if self.soft and self.gait_on:
            # no leg sheds load while a landing foot is in the air (the body would sink onto it); then
            # the shedding rate rises as the landing legs' load rate does (stopping too: the last landing)
            if np.any(self.landing & ~touching):
                self.unload_rate_mps[:] = 0.0
            else:
                self.unload_rate_mps = np.minimum(self.unload_rate_mps + SOFT_LOAD_ACCEL_MPS2 * self.dt, self._ramp_rate_mps())
            down = self.unload_rate_mps * self.dt
        self.pen_leg = self.pen_leg + np.clip(target - self.pen_leg, -down, self.load_rate_mps * self.dt)

    def _ramp_rate_mps(self) -> float:
        """The load ramp's rate: the compression of a leg carrying half the weight over ``LOAD_RAMP``."""
        return self._pen_nominal(2) / (LOAD_RAMP * self.period)

    def _update_landing(self, x: np.ndarray, stance: np.ndarray, touching: np.ndarray) -> None:
        """"soft" touchdown: each landing leg's load rate (module doc, "Touchdown")."""
        full = self._ramp_rate_mps()
        if not self.soft:
            self.load_rate_mps[:] = full
            return
        surface = np.array([leg.anchor_W[2] for leg in self.legs])
        h_m = self.rom.foot_from_joints(x, self.q_applied)[:, 2] - surface
        self.landing &= stance & ~(touching & (self.load_rate_mps >= full))
        # in the air the descent may be fast (no force); only the speed at contact matters.  Capped at
        # the ramp's rate instead, a foot 1-2 mm high (the body's roll) landed late, and the pair it
        # relieved lifted off still loaded (docs/simulation.md)
        approach = self.wc.touchdown_speed_mps + SOFT_APPROACH_GAIN_PER_S * np.maximum(h_m, 0.0)
        load_in = np.minimum(self.load_rate_mps + SOFT_LOAD_ACCEL_MPS2 * self.dt, full)
        self.load_rate_mps = np.where(self.landing, np.where(touching, load_in, approach), full)

    def _pen_nominal(self, n_stance: int) -> float:
        return self.mass * self.g / (max(n_stance, 1) * self.k_p)

    def _touchdown_target(self, x: np.ndarray, i: int, t_remaining: float, w_cmd: float) -> np.ndarray:
        yaw_td = float(self.pose_w[2]) + w_cmd * t_remaining
        hip_xy = self.rom.hips_body[i, :2]
        v_W = np.asarray(x[6:8])
        p_td = self.pose_w[:2] + self.v_des_W * t_remaining
        p_td = p_td + (rot_z(yaw_td)[:2, :2] @ hip_xy)
        p_td = p_td + 0.5 * (self.t_stance + self.lead_s) * self.v_des_W + self.wc.raibert_k * (v_W - self.v_des_W)
        z = self.surface_z(p_td[0], p_td[1], self.p_des[2] - self.h_stand)
        return np.array([p_td[0], p_td[1], z])

    # ------------------------------------------------------------------ step
    def step(self, t_s: float, x: np.ndarray, v_cmd: float, w_cmd: float, grf_N: np.ndarray) -> tuple[np.ndarray, np.ndarray, WalkStepInfo]:
        """One control period: returns (q_k, q̇_k, info)."""
        dt = self.dt
        x = np.asarray(x, float)
        # commanded speed ramp (the nominal; the RG bounds what the feet can do)
        dv = self.wc.accel_mps2 * dt
        self.v_cmd = float(np.clip(v_cmd, self.v_cmd - dv, self.v_cmd + dv))
        self.yaw_des = self.yaw_des + w_cmd * dt
        self.v_des_W = self.v_cmd * np.array([np.cos(self.yaw_des), np.sin(self.yaw_des)])
        self.p_des[:2] = self.p_des[:2] + self.v_des_W * dt
        # no wind-up if the body lags (slip, RG): keep the desired pose near the actual one
        err = self.p_des[:2] - x[:2]
        n = float(np.linalg.norm(err))
        if n > 0.05:
            self.p_des[:2] = x[:2] + err * (0.05 / n)
        yerr = wrap_angle(self.yaw_des - float(x[5]))
        if abs(yerr) > 0.15:
            self.yaw_des = float(x[5]) + float(np.sign(yerr)) * 0.15
        yerr_w = wrap_angle(float(self.pose_w[2]) - float(x[5]))  # the applied heading, likewise
        if abs(yerr_w) > 0.15:
            self.pose_w[2] = float(x[5]) + float(np.sign(yerr_w)) * 0.15
        # gait: stance/swing per leg
        for i, leg in enumerate(self.legs):
            if not self.gait_on:
                continue
            ph = self._phase(t_s + dt, i)
            want_stance = ph < DUTY or ph >= 1.0 - self.lead_s / self.period
            if leg.stance and not want_stance and not self.stop_requested:
                leg.stance = False
                leg.liftoff_W = leg.anchor_W - np.array([0.0, 0.0, self.pen_leg[i]])  # where its reference is
                leg.swing_t0_s = t_s
                leg.touchdown_W = self._touchdown_target(x, i, self.t_swing - self.lead_s, w_cmd)
            elif not leg.stance and want_stance and (t_s + dt - leg.swing_t0_s) >= 0.5 * self.t_swing:
                leg.stance = True
                leg.anchor_W = leg.touchdown_W.copy()
                # the swing ended clearance_m above the surface; the rate-limited load ramp lowers
                # the foot from there, so it meets the ground slowly (see _update_load)
                self.pen_leg[i] = -self.clearance_m
                self.landing[i] = self.soft
        # ("soft": once every landing has finished, so the last one lands as every other does)
        if self.stop_requested and all(leg.stance for leg in self.legs) and not np.any(self.landing):
            self.gait_on = False
        stance = np.array([leg.stance for leg in self.legs])
        n_st = int(stance.sum())
        touching = np.asarray(grf_N, float)[:, 2] >= self.cfg.contact_force_N
        self._update_landing(x, stance, touching)
        self._update_load(t_s + dt, stance, touching)
        zs = self.surface_z(x[0], x[1], self.p_des[2] - self.h_stand)
        self.p_des[2] = zs + self.h_stand
        # swing-foot targets in the world (independent of the applied pose)
        swing_W = {}
        for i, leg in enumerate(self.legs):
            if not leg.stance:
                t_motion = self.t_swing - self.lead_s
                s = min((self._phase(t_s + dt, i) - DUTY) / (1.0 - DUTY - self.lead_s / self.period), 1.0)
                if s < 0.7:
                    leg.touchdown_W = self._touchdown_target(x, i, max(t_motion * (1 - s), 0.0), w_cmd)
                frac, _ = cycloid(s)
                lo = leg.liftoff_W
                td = leg.touchdown_W + np.array([0.0, 0.0, self.clearance_m])
                p = lo + (td - lo) * frac
                p[2] += self.wc.step_height_m * 0.5 * (1.0 - np.cos(2 * np.pi * min(max(s, 0.0), 1.0)))
                swing_W[i] = p
        z_des = float(self.p_des[2])
        # every foot's reference in the world: stance feet at their anchors (lowered by the load
        # ramp), swing feet on their cycloids; both relative to the applied pose, so the references
        # stay continuous at lift-off and touchdown (a step in l kicks through the damper)
        targets_W = np.array([swing_W[i] if i in swing_W else leg.anchor_W - np.array([0.0, 0.0, self.pen_leg[i]]) for i, leg in enumerate(self.legs)])
        loaded = stance & touching
        period_at, h_pose, jac_pose = self._lookahead(x, targets_W, z_des, np.repeat(loaded, 5))

        # The reference governor acts on the stance legs' planar sweep rate x_w = (v_x, v_y, ω_z)
        # in the world: the applied pose advances by dt·x_w, the joint references q_k follow by
        # inverse kinematics.  x_r is the unicycle's (velocity, yaw rate).
        x_r = np.array([self.v_des_W[0], self.v_des_W[1], w_cmd])
        if self.gait_on and not self.stop_requested:
            x_r[:2] += self.balance_gain * lean_offset_m(x, z_des - self.h_stand)
        info = WalkStepInfo(stance=stance.copy())
        base = self.pose_w.copy()

        def pose_of(v: np.ndarray) -> np.ndarray:
            return base + dt * v

        if loaded.any() and (self.rg is not None or self.evaluate_nominal):
            h = lambda v: h_pose(pose_of(v))  # noqa: E731
            jac = (lambda v: dt * jac_pose(pose_of(v))) if jac_pose is not None else None  # noqa: E731
            info.rg_min_h_nominal = float(np.min(h(x_r)))
            if self.rg is not None and info.rg_min_h_nominal >= 0.0:
                # applying x_r now keeps every stance foot inside its pyramid over the next
                # period (the lookahead is from the current state): the governor passes it
                self.v_w = x_r.copy()
                info.rg_min_h = info.rg_min_h_nominal
            elif self.rg is not None:
                out = self.rg.step(self.v_w, x_r, h, dt, jac=jac)
                # hard bound: the applied sweep stays within V_W_MAX of the nominal one (P-metric)
                dv_w = out.x_w - x_r
                nrm = float(np.linalg.norm(dv_w * self.rg_scale))
                v_new = x_r + dv_w * (min(1.0, V_W_MAX / nrm) if nrm > 0 else 1.0)
                # and it changes no faster than SWEEP_ACCEL_FRAC of what friction can accelerate the
                # body with, mu_rg g (P-metric): the lookahead sees one period, and a sweep it passes
                # there can still be one the feet cannot follow over the next ones (a 0.3 m/s step
                # from standing slid them)
                step_w = v_new - self.v_w
                n_step = float(np.linalg.norm(step_w * self.rg_scale))
                cap = self.sweep_accel_frac * self.mu_rg_at(np.array([leg.anchor_W for leg in self.legs])[stance]) * self.g * dt
                self.v_w = self.v_w + step_w * (cap / n_step) if n_step > cap else v_new
                info.rg_min_h = float(np.min(out.h_w))
                info.rg_active = bool(np.max(np.abs(out.x_w - x_r) * self.rg_scale) > 1e-6)
            else:
                self.v_w = x_r
                info.rg_min_h = info.rg_min_h_nominal
        else:
            self.v_w = x_r if self.rg is None else self.v_w
        self.pose_w = pose_of(self.v_w)
        # the nominal pose follows the applied one (the unicycle closes the loop on waypoints)
        self.p_des[:2] = self.pose_w[:2]
        self.yaw_des = float(self.pose_w[2])
        info.period = period_at(self.pose_w)
        u = info.period.u if info.period is not None else self._joints_python(self.pose_w, targets_W, z_des)
        q_new, qd = u[U.q].copy(), u[U.qd].copy()
        self.q_applied = q_new
        return q_new, qd, info

    def _joints_python(self, pose: np.ndarray, targets_W: np.ndarray, z_des: float) -> np.ndarray:
        """Reference path: u (28,) of all legs for the applied planar pose (x, y, yaw), numpy IK."""
        p_w = np.array([pose[0], pose[1], z_des])
        R_w = rot_z(float(pose[2]))
        feet_ref_B = (targets_W - p_w) @ R_w  # row i: R_w^T (target_i - p_w)
        q = self._unwrap(self.rom.joints_from_foot_body(feet_ref_B), self.q_applied)
        return np.concatenate([q, (q - self.q_applied) / self.dt, np.zeros(4)])

    def _lookahead(
        self, x: np.ndarray, targets_W: np.ndarray, z_des: float, rows: np.ndarray
    ) -> tuple[Callable[[np.ndarray], Optional[Period]], Callable[[np.ndarray], np.ndarray], Optional[Callable[[np.ndarray], np.ndarray]]]:
        """(period(pose), h(pose), dh/dpose or None) for this step.

        h_r(q_d, q̇_d, x_w): the friction pyramid (``pyramid_faces``, μ_rg) of each loaded
        stance foot's contact force one control period ahead, predicted by the ROM itself
        with the candidate reference applied; ``rows`` selects the loaded feet's faces (an
        unloading foot's rows have no useful gradient).  Compiled: one generated-C call per
        candidate pose (cached, so the applied pose's period is the lookahead already run) and
        the Jacobian by AD; reference path: numpy IK and ``rom.advance``, Jacobian None (the
        RG then takes forward differences) and no period.
        """
        rom = self.rom
        if not self.compiled:

            def h_py(pose: np.ndarray) -> np.ndarray:
                u = self._joints_python(pose, targets_W, z_des)
                o = rom.outputs(rom.advance(x, u, self.n_sub), u)
                f, mu = o["grf_N"], self.mu_rg_feet(o["foot_W"])
                return np.stack(pyramid_faces(f[:, 0], f[:, 1], f[:, 2], mu), axis=1).reshape(-1)[rows]

            return (lambda pose: None), h_py, None

        w = np.concatenate([targets_W.reshape(-1), [z_des], self.q_applied, [self.dt, self.mu_rg_fixed, self.mu_safety]])
        runs: dict[bytes, tuple[np.ndarray, Period]] = {}

        def run(pose: np.ndarray) -> tuple[np.ndarray, Period]:
            key = pose.tobytes()
            r = runs.get(key)
            if r is None:
                h, u, xn, e, smp = self._walk_fn(x, pose, w, rom.params)
                r = runs[key] = (h.reshape(-1).copy(), Period(u.reshape(-1).copy(), xn.reshape(-1).copy(), e.reshape(-1).copy(), smp.reshape(-1).copy()))
            return r

        def jac(pose: np.ndarray) -> np.ndarray:
            return self._walk_jac_fn(x, pose, w, rom.params)[1][rows].copy()

        return (lambda pose: run(pose)[1]), (lambda pose: run(pose)[0][rows]), jac

    def mu_rg_feet(self, feet_W: np.ndarray) -> np.ndarray:
        """The RG's pyramid coefficient for each foot (4,): simulation.rg.mu, or the surface's mu_c, times mu_safety."""
        if self.mu_rg_fixed > 0:
            return np.full(len(feet_W), self.mu_rg_fixed)
        return self.mu_safety * self.rom.friction_under(feet_W)[1]

    def mu_rg_at(self, points_W: np.ndarray) -> float:
        """The lowest RG coefficient over ``points_W`` (the stance feet; the ground's if none)."""
        pts = np.asarray(points_W, float).reshape(-1, 3)
        if len(pts) == 0:
            pts = np.zeros((1, 3))
        return float(np.min(self.mu_rg_feet(pts)))

    @staticmethod
    def _unwrap(q: np.ndarray, ref: np.ndarray) -> np.ndarray:
        q = q.copy()
        for k in range(4):
            for j in (0, 1):
                c = 3 * k + j
                q[c] = ref[c] + wrap_angle(q[c] - ref[c])
        return q
