"""Settings of the closed-loop tracking simulation (``mmplan simulate``).

Frozen, typed, ``extra="forbid"`` like the rest of the experiment schema;
the Experiment carries one as ``simulation: SimulationConfig``.  Units are
SI and named in the comments.  Defaults are tuned for the reduced-order
Husky Carbon model (``mmplan.sim.rom``) at the default control rate.
"""

from __future__ import annotations

from pathlib import Path
from typing import Literal, Optional

from pydantic import Field, model_validator

from mmplan.config_base import ConfigModel


class ReferenceGovernorConfig(ConfigModel):
    """The explicit RG of paper eqs. 4-6 on the stance legs' sweep rate (v_x, v_y, yaw rate), hence their joint references."""

    enabled: bool = True  # off: the nominal leg references go to the joints unchanged (ablation)
    alpha_r: float = Field(60.0, ge=0)  # 1/s, α_r: direct convergence of x_w to x_r
    alpha_t: float = Field(60.0, ge=0)  # 1/s, α_t: sliding along the constraint boundary
    alpha_n: float = Field(120.0, ge=0)  # 1/s, α_n: return onto the boundary along the normals
    mu: Optional[float] = Field(None, gt=0)  # friction-pyramid coefficient; None: the model's dry (kinetic) coefficient
    mu_safety: float = Field(0.9, gt=0, le=1)  # -, the RG keeps the demanded |f_t| <= mu_safety·μ·f_z (a band inside the pyramid)
    feasibility_tol: float = Field(1e-9, ge=0)  # N, round-off accepted on h = 0
    # how v_n returns an infeasible x_w onto h = 0 (sim.rg): "gauss_newton", the Gauss-Newton step
    # within the constraint normals capped at eq. 5's speed; "eq5", the paper's ±α_n Σ r_k r_kᵀ e as written
    normal_step: Literal["gauss_newton", "eq5"] = "gauss_newton"


class FrictionGaitRow(ConfigModel):
    """The RG-limited trot on surfaces of kinetic friction mu_kinetic (``sim.friction_gait``)."""

    mu_kinetic: float = Field(gt=0, le=2)  # -, mu_c of the surface
    speed_mps: float = Field(gt=0)  # m/s, the fastest trot the walker with the RG holds in the pyramid there
    yaw_rate_radps: float = Field(gt=0)  # rad/s, the fastest turn it holds while trotting at that speed
    energy_per_m_J: float = Field(gt=0)  # J/m, joint work of that trot per metre (mechanical power model)


# python benchmarks/friction_gait.py --mu 0.54,0.4,0.3,0.25,0.2,0.17,0.15,0.12,0.1 (2026-12-23; bristle
# feet, soft touchdown, braking at 0.15 m/s^2): trot trials at 0.3/0.2/0.15/0.1/0.05 m/s and
# 0.15/0.3/0.45/0.6 rad/s, 4 s each, and a stop from each speed, RG on.  mu_c 0.15 holds a straight
# trot at every speed but no stop (1-5 violations), 0.12 and 0.1 not even the trot, so 0.17 is the
# lowest walkable friction.  The turn rates are as measured (0.25 held 0.6 rad/s at -0.2 mN, inside
# the 1 mN tolerance, where 0.3 and 0.4 left the pyramid by 8-12 mN).
DEFAULT_FRICTION_GAIT = (
    FrictionGaitRow(mu_kinetic=0.17, speed_mps=0.2, yaw_rate_radps=0.15, energy_per_m_J=3.03),
    FrictionGaitRow(mu_kinetic=0.2, speed_mps=0.3, yaw_rate_radps=0.3, energy_per_m_J=2.56),
    FrictionGaitRow(mu_kinetic=0.25, speed_mps=0.3, yaw_rate_radps=0.6, energy_per_m_J=2.55),
    FrictionGaitRow(mu_kinetic=0.3, speed_mps=0.3, yaw_rate_radps=0.45, energy_per_m_J=2.54),
    FrictionGaitRow(mu_kinetic=0.4, speed_mps=0.3, yaw_rate_radps=0.45, energy_per_m_J=2.54),
    FrictionGaitRow(mu_kinetic=0.54, speed_mps=0.3, yaw_rate_radps=0.6, energy_per_m_J=2.57),
)


class WalkConfig(ConfigModel):
    """Trot gait and the unicycle-style waypoint controller."""

    # the commanded forward speed is model.gait.speed_mps (the trot whose cost the planner uses), or
    # slower where friction_gait says the surface under the feet holds only a slower trot; its turn
    # while walking is capped at that row's yaw_rate_radps too
    accel_mps2: float = Field(0.3, gt=0)  # m/s^2, ramp of the commanded speed
    # m/s^2, the deceleration to a final target (a walk segment's stop).  Braking at accel_mps2 on
    # mu_c 0.2 left the pyramid at the stop (the body pitches onto the front feet); 0.15 held it
    # (docs/simulation.md, "The defaults: bristle feet, soft touchdown, gentle braking")
    brake_mps2: float = Field(0.15, gt=0)
    yaw_rate_max_radps: float = Field(0.6, gt=0)  # rad/s, commanded turn rate limit (in place; walking, also friction_gait's)
    heading_kp: float = Field(1.5, ge=0)  # 1/s, yaw-rate command per rad of heading error
    turn_in_place_rad: float = Field(0.35, gt=0)  # rad, walk forward only once facing the waypoint within this
    waypoint_tolerance_m: float = Field(0.12, gt=0)  # m, an intermediate walk waypoint counts as reached
    gait_period_s: float = Field(0.36, gt=0)  # s, one full trot cycle (two diagonal stances)
    step_height_m: float = Field(0.05, gt=0)  # m, swing-foot apex above the touchdown height
    stand_height_m: Optional[float] = Field(None, gt=0)  # m, body COM above the feet; None: the model's standing height
    raibert_k: float = Field(0.03, ge=0)  # s, foot placement gain on the body-velocity error
    # how a swing foot meets the ground (sim.control_walk, "Touchdown"; soft is what the bristle feet
    # need: docs/simulation.md, "Static friction"): "soft" ends the swing
    # touchdown_lead_s early, touchdown_clearance_m above the surface, lowers the foot by its
    # measured height to arrive at touchdown_speed_mps, holds the unloading pair's load until the
    # landing feet touch, and ramps the load in; "clearance" ends the swing 2 mm above the surface
    # and lowers the foot at the load ramp's rate (it lands at 0.1-0.15 m/s: with the bristle
    # contact env_d's wet floor then leaves the pyramid; docs/simulation.md, "Static friction")
    touchdown: Literal["clearance", "soft"] = "soft"
    touchdown_speed_mps: float = Field(0.02, gt=0)  # m/s, "soft": the foot's descent rate at contact (before the body's motion)
    touchdown_lead_s: float = Field(0.02, ge=0)  # s, "soft": the swing's motion ends this early (the landing descent takes it)
    touchdown_clearance_m: float = Field(0.001, ge=0)  # m, "soft": the swing ends this far above the surface
    # 1/s, "soft": the nominal sweep gains this x the COM's offset over the feet that the body's roll
    # and pitch make (sim.control_walk, "Balance"); 0 switches it off.  Trials on mu_c 0.2 from
    # standing (0.1-0.3 m/s, 0-0.3 rad/s): 3 and 5 /s left the pyramid in some, 8-12 in none
    balance_gain_per_s: float = Field(10.0, ge=0)
    # the RG-limited gait per friction, ascending in mu_kinetic: a surface has the row of the largest
    # mu_kinetic not above its mu_c; below the first row's mu_kinetic it is not walkable
    friction_gait: tuple[FrictionGaitRow, ...] = Field(DEFAULT_FRICTION_GAIT, min_length=1, max_length=8)  # 8: the compiled walking block's rows

    @model_validator(mode="after")
    def _ascending(self) -> "WalkConfig":
        mus = [r.mu_kinetic for r in self.friction_gait]
        if any(b <= a for a, b in zip(mus, mus[1:])):
            raise ValueError(f"friction_gait: mu_kinetic must be strictly ascending, got {mus}")
        return self

    def gait_at(self, mu_kinetic: float) -> Optional[FrictionGaitRow]:
        """The row for a surface of kinetic friction ``mu_kinetic``; None: not walkable."""
        rows = [r for r in self.friction_gait if r.mu_kinetic <= mu_kinetic + 1e-12]
        return rows[-1] if rows else None

    @property
    def lowest_walkable_mu(self) -> float:
        return self.friction_gait[0].mu_kinetic


class FlightConfig(ConfigModel):
    """Quadrotor controller on the four knee thrusters."""

    # the cruise speed along a flight segment is model.flight_speed_mps (the planner's v_f)
    accel_mps2: float = Field(0.8, gt=0)  # m/s^2, ramp of the along-path speed
    waypoint_tolerance_m: float = Field(0.2, gt=0)  # m, an intermediate fly waypoint counts as reached
    landing_tolerance_m: float = Field(0.1, gt=0)  # m, horizontal error allowed before the final descent
    kp_pos: float = Field(9.0, ge=0)  # 1/s^2, position gain
    kd_pos: float = Field(6.0, ge=0)  # 1/s, velocity gain
    kp_att: float = Field(60.0, ge=0)  # 1/s^2, roll/pitch gain
    kd_att: float = Field(14.0, ge=0)  # 1/s, roll/pitch rate gain
    kp_yaw: float = Field(8.0, ge=0)  # 1/s^2, yaw gain
    kd_yaw: float = Field(5.0, ge=0)  # 1/s, yaw rate gain
    max_tilt_rad: float = Field(0.35, gt=0, lt=1.2)  # rad, commanded roll/pitch limit
    # the thrust limit is the rotor's, model.rotor.max_thrust_N
    descent_speed_mps: float = Field(0.3, gt=0)  # m/s, final vertical descent to touchdown
    takeoff_height_m: float = Field(0.3, ge=0)  # m, vertical climb before heading along the first flight edge


class TransformConfig(ConfigModel):
    """The UAV configuration the transformation routines fold the legs into.

    Timings and leg lengths of the routines come from ``model.transition`` (the
    ROM's ModelConfig), the same numbers the transition-cost calibration uses.
    """

    fly_phi_rad: float = Field(1.5708, ge=0, le=1.75)  # rad, |hip frontal angle| with the legs out sideways (thrust axes up)
    fly_psi_rad: float = Field(0.0, ge=-0.5, le=0.5)  # rad, hip sagittal angle in the UAV configuration (0: thrust straight up)


class SimulationConfig(ConfigModel):
    """Closed-loop tracking of a plan on the reduced-order model."""

    control_rate_Hz: float = Field(500.0, gt=0)  # Hz, controller and RG update rate (ROM steps at its own dt)
    # m, the goal counts as reached when the final base point is this close to it; the walking
    # controller aims at 0.6 of it, so that the stop (deceleration, settling) lands inside
    goal_tolerance_m: float = Field(0.15, gt=0)
    max_time_s: float = Field(600.0, gt=0)  # s, simulated-time budget
    time_scale_max: float = Field(4.0, gt=0)  # max_time_s is also capped at this times the plan's nominal duration + 60 s
    record_rate_Hz: float = Field(100.0, gt=0)  # Hz, samples written to the trajectory file
    contact_force_N: float = Field(1.0, ge=0)  # N, a foot with f_z above this is in stance for the friction check
    cone_tolerance_N: float = Field(1e-3, ge=0)  # N, a stance foot violates its pyramid when the margin is below -this
    slip_speed_mps: float = Field(0.02, gt=0)  # m/s, a stance foot faster than this over the ground is slipping
    collision_tolerance_m: float = Field(0.01, ge=0)  # m, body-box penetration into a world box counted as collision
    # -, stated band: simulated energy within this fraction of the plan priced at the flight
    # controller's own speed profile (sim.energy_budget explains the split against the raw plan)
    energy_band_frac: float = Field(0.15, gt=0)
    # m/s, replaces model.ground.sign_velocity_mps (the tanh regularisation of sgn in eq. 3 at the
    # skids, and at the feet with model.ground.foot_contact: regularised) for the tracking run;
    # None keeps the model's (1e-4 m/s = v_s/10).  1e-3 m/s (= v_s) caps the friction at mu_c, so
    # mu_s never acts there: with the default bristle feet (which hold static friction) it only
    # concerns the skids, and regularised feet; at 1e-4 m/s the trot's four-foot handovers load
    # regularised unloading feet beyond the mu_c pyramid (docs/simulation.md, "Static friction in
    # the tracking run").
    friction_sign_velocity_mps: Optional[float] = Field(1e-3, gt=0)
    output_dir: Path = Path("out/sim")  # trajectory, summary and figures go here (one sub-folder per experiment)
    rg: ReferenceGovernorConfig = ReferenceGovernorConfig()
    walk: WalkConfig = WalkConfig()
    fly: FlightConfig = FlightConfig()
    transform: TransformConfig = TransformConfig()

    @model_validator(mode="after")
    def _record_not_faster(self) -> "SimulationConfig":
        if self.record_rate_Hz > self.control_rate_Hz:
            raise ValueError(f"record_rate_Hz ({self.record_rate_Hz}) must not exceed control_rate_Hz ({self.control_rate_Hz})")
        return self

    @property
    def walk_stop_tolerance_m(self) -> float:
        """m, how close a walk segment's last waypoint (the goal or a take-off point) is walked to:
        0.6 of ``goal_tolerance_m``, so that the stop lands inside the goal's tolerance."""
        return self.goal_tolerance_m * 0.6
