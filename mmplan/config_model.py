"""Parameters of the reduced-order model (ROM) of a Husky-Carbon-class robot.

Frozen, typed models; units are SI and named in the field comments together
with where each number comes from.  "Husky MATLAB model" means the public
MATLAB/Simulink reduced-order model of NU's Husky (Northeastern SiliconSynapse
lab), which gives the body mass (about 4.4 kg), the ground stiffness k_p =
8000 N/m, mu_s = 0.6, mu_c = 0.9 mu_s and the Stribeck velocity v_s = 1e-3 m/s.
Every other number is an *engineering estimate* for a robot of this size
(about 0.45 m tall, 0.6 m x 0.4 m footprint, Ramezani et al. 2021) and is
labelled so.  The experiment schema embeds :class:`ModelConfig` as
``model:`` so any value can be overridden from YAML.

Body frame: x forward, y left, z up, origin at the body centre of mass (COM).
Legs in ``LEG_NAMES`` order FL, FR, HL, HR (front/hind, left/right).
"""

from __future__ import annotations

import math

from typing import Literal

from pydantic import Field, field_validator, model_validator

from mmplan.config_base import ConfigModel

Vec3 = tuple[float, float, float]
LegVec3 = tuple[Vec3, Vec3, Vec3, Vec3]


class GroundConfig(ConfigModel):
    """Compliant ground and Stribeck friction (paper eq. 3)."""

    k_p_N_per_m: float = Field(8000.0, gt=0)  # N/m, normal stiffness per contact point (Husky MATLAB model)
    # N s/m, normal damping per contact point.  Engineering estimate: damping ratio
    # about 0.5 for one foot carrying a quarter of 4.4 kg on 8000 N/m (2*0.5*sqrt(8000*1.1) = 94).
    k_d_N_s_per_m: float = Field(100.0, ge=0)
    mu_s: float = Field(0.6, gt=0)  # -, static friction coefficient (Husky MATLAB model)
    mu_c: float = Field(0.54, gt=0)  # -, Coulomb (dry) coefficient = 0.9 mu_s (Husky MATLAB model)
    v_s_mps: float = Field(1e-3, gt=0)  # m/s, Stribeck velocity (Husky MATLAB model)
    # N s/m, viscous friction coefficient mu_v.  Engineering estimate: small, so
    # that at 0.3 m/s slip it adds 0.03 N, well below the dry friction of a foot.
    mu_v_N_s_per_m: float = Field(0.1, ge=0)
    # m/s, regularisation of sgn(v) in eq. 3: sgn(v) ~ tanh(v / v_reg).
    # A numerical device, not physics: the implicit integrator handles the resulting
    # stiffness (slope mu N / v_reg).  v_reg << v_s keeps the static peak mu_s of eq. 3.
    # 0 means the exact discontinuous sign (only sensible with tiny dt).  The feet use it too
    # unless foot_contact is "bristle".
    sign_velocity_mps: float = Field(1e-4, ge=0)
    # the feet's tangential law: "bristle" (the elasto-plastic bristle below: static friction with
    # no creep; with simulation.walk.touchdown: soft it holds env A's and env_d's pyramids) or
    # "regularised" (eq. 3 with sgn ~ tanh(v / v_reg), as the skids: at the tracking run's v_reg =
    # v_s the friction never exceeds mu_c, and at v_s/10 the trot's handovers leave the pyramid;
    # docs/simulation.md, "Static friction")
    foot_contact: Literal["regularised", "bristle"] = "bristle"
    # The feet's tangential contact: a bristle deflection z per foot and axis (elasto-plastic,
    # sim.rom_model._foot_force), f_t = -f_z (sigma_0 z + sigma_1 dz/dt) - mu_v v with
    # sigma_0 = mu_s / breakaway and sigma_1 = sigma_0 damping, mu_s the surface's.
    # m, the deflection at which a bristle carries mu_s f_z.  Engineering estimate for a rubber
    # foot pad: 60 um (sigma_0 = 1e4 1/m on mu_s = 0.6, about 100 kN/m per foot at half the
    # weight): stiff enough that a held foot deflects far slower than v_s, so mu_s holds; soft
    # enough that the sub-mm/s mismatches between the stance feet of position-driven massless
    # legs stay inside the pyramid; the same on every surface as a fraction of its friction
    # (docs/simulation.md, "Static friction in the tracking run").
    bristle_breakaway_m: float = Field(6e-5, gt=0)
    # s, sigma_1 / sigma_0: a damping ratio of 0.16 for the body on its stance feet on mu_s = 0.6
    # (critical: 2 / sqrt(sigma_0 g) = 6.4 ms).  Near critical, env A's walk leaves the pyramid
    # more often and the trot's joint energy needs a smaller step (docs/simulation.md).
    bristle_damping_s: float = Field(1e-3, ge=0)
    # s, a foot off the ground (or not pressing) relaxes its bristle to 0 at this time constant
    bristle_relax_s: float = Field(5e-3, gt=0)
    # m, a contact point is "on" a surface when it is inside the surface's xy
    # rectangle and at most this far below its top; otherwise the next surface
    # below applies (so a foot beside a platform is not pushed onto its top).
    max_penetration_m: float = Field(0.05, gt=0)

    @model_validator(mode="after")
    def _coulomb_below_static(self) -> "GroundConfig":
        if self.mu_c > self.mu_s:
            raise ValueError(f"mu_c ({self.mu_c}) must not exceed mu_s ({self.mu_s})")
        return self


class RotorConfig(ConfigModel):
    """Thrusters: one propeller at each knee, thrust along the hip sagittal axis.

    Power from actuator-disk momentum theory with a figure of merit,
    P = T^1.5 / (FM sqrt(2 rho A)) per rotor (Leishman, *Principles of
    Helicopter Aerodynamics*, 2nd ed., ch. 2-3).
    """

    diameter_m: float = Field(0.254, gt=0)  # m, 10-inch propeller (engineering estimate for a 4.4 kg quadrotor)
    air_density_kg_per_m3: float = Field(1.225, gt=0)  # kg/m^3, ISA sea level
    figure_of_merit: float = Field(0.6, gt=0, le=1)  # -, 0.5-0.7 for small rotors (Leishman ch. 2)
    # m, reaction-torque-to-thrust ratio k_tau = Q/T = (C_Q/C_T) D.  Engineering
    # estimate: C_Q/C_T ~ 0.06 for hobby propellers, D = 0.254 m.
    torque_per_thrust_m: float = Field(0.016, ge=0)
    max_thrust_N: float = Field(30.0, gt=0)  # N, per rotor (engineering estimate: about 2.8x hover thrust)
    # -, spin sense of each rotor about its thrust axis (+1 counter-clockwise):
    # diagonal pairs spin alike so the reaction torques cancel in hover.
    spin: tuple[int, int, int, int] = (1, -1, -1, 1)

    @field_validator("spin")
    @classmethod
    def _unit(cls, v: tuple[int, int, int, int]) -> tuple[int, int, int, int]:
        if any(s not in (-1, 1) for s in v):
            raise ValueError(f"every spin must be +1 or -1, got {list(v)}")
        return v


class TrotGaitConfig(ConfigModel):
    """Walking speed of the tracking controller, and the reference trot compiled with the model (sim/gait.py)."""

    speed_mps: float = Field(0.3, gt=0)  # m/s, forward speed: the walking controller's command (and the cost table's walk_speed_mps)
    period_s: float = Field(0.4, gt=0)  # s, one full gait cycle (engineering estimate, 2.5 Hz trot)
    duty_factor: float = Field(0.6, gt=0.5, lt=1)  # -, stance fraction; > 0.5 gives four-foot support phases
    step_height_m: float = Field(0.05, gt=0)  # m, swing-foot clearance
    body_height_m: float = Field(0.35, gt=0)  # m, commanded COM height above the ground
    settle_s: float = Field(0.5, ge=0)  # s, standing still before the gait starts
    ramp_s: float = Field(1.0, ge=0)  # s, speed ramp from 0 to speed_mps
    measure_s: float = Field(4.0, gt=0)  # s, steady-state window whose energy and distance give C_w
    control_period_s: float = Field(1e-3, gt=0)  # s, controller rate (1, 2, 5 or 10 integration steps)
    # PD through the leg lengths (sim/gait.py): foot height offset dz per unit error.
    # Defaults 0: feet flat in the body frame already level the body through the
    # stiff ground whenever four feet are down (see sim/gait.py).
    kp_z: float = Field(0.0, ge=0)  # -, m of leg length per m of height error
    kd_z: float = Field(0.0, ge=0)  # s, m of leg length per m/s of vertical speed
    kp_att: float = Field(0.0)  # -, tilt of the foot plane per rad of attitude error (0: feet flat in the body frame)
    kd_att: float = Field(0.0)  # s, m of foot-plane tilt per rad/s (times the hip offset)


class TransitionConfig(ConfigModel):
    """Legged <-> aerial transformation sequences (paper Fig. 5 B, C).

    Legged -> aerial: crouch until the landing skids touch the ground and the
    feet lift off, swing the legs out sideways (hip frontal angle to +-90 deg),
    extend them to the flight length.  Aerial -> legged: the reverse, ending
    with standing up.
    """

    crouch_leg_length_m: float = Field(0.08, gt=0)  # m, shorter than the skid depth so the feet clear the ground
    flight_leg_length_m: float = Field(0.25, gt=0)  # m, leg length in the quadrotor configuration
    crouch_s: float = Field(1.5, gt=0)  # s, stand -> crouch (and crouch -> stand)
    reorient_s: float = Field(1.0, gt=0)  # s, hip frontal 0 <-> +-90 deg
    extend_s: float = Field(0.5, gt=0)  # s, crouch length <-> flight length
    settle_s: float = Field(0.3, ge=0)  # s, hold at the start and at the end of each sequence


class ModelConfig(ConfigModel):
    """Reduced-order model parameters (paper section II).

    Legs are massless virtual legs: per leg the hip frontal angle phi (about
    body x), hip sagittal angle psi (about the rotated y axis) and leg length l;
    the foot sits at hip + l * R_x(phi) R_y(psi) (-z).
    """

    mass_kg: float = Field(4.4, gt=0)  # kg, whole robot lumped into the body (Husky MATLAB model)
    # kg m^2, principal inertia about the COM (Ixx, Iyy, Izz).  Engineering
    # estimate: a uniform 0.40 x 0.30 x 0.15 m box of 4.4 kg.
    inertia_kgm2: Vec3 = (0.0413, 0.0669, 0.0917)
    gravity_mps2: float = Field(9.81, gt=0)  # m/s^2
    # m, hip joint centres in the body frame, FL, FR, HL, HR.  Engineering
    # estimate from the 0.6 x 0.4 m footprint: 0.35 m between hips fore-aft, 0.20 m sideways.
    hips_m: LegVec3 = ((0.175, 0.10, 0.0), (0.175, -0.10, 0.0), (-0.175, 0.10, 0.0), (-0.175, -0.10, 0.0))
    stand_leg_length_m: float = Field(0.35, gt=0)  # m, nominal leg length standing (about 0.45 m overall height)
    leg_length_min_m: float = Field(0.05, gt=0)  # m, inverse kinematics clamps to [min, max]
    leg_length_max_m: float = Field(0.45, gt=0)  # m
    # m, distance of the thruster (knee propeller) from the hip along the leg
    # (engineering estimate: thigh length of a 0.35 m leg).
    thruster_distance_m: float = Field(0.20, gt=0)
    # m, landing-skid contact points on the body (body frame): the body rests on
    # them while the legs reorient during a transformation (engineering estimate).
    skids_m: LegVec3 = ((0.12, 0.08, -0.12), (0.12, -0.08, -0.12), (-0.12, 0.08, -0.12), (-0.12, -0.08, -0.12))
    ground: GroundConfig = GroundConfig()
    rotor: RotorConfig = RotorConfig()
    # s, integration step of the linearly implicit Rosenbrock integrator (ROS2);
    # convergence under halving is tested (tests/sim/test_rom_convergence.py).
    dt_s: float = Field(2.5e-4, gt=0, le=5e-3)
    # "ros2" (L-stable W-method, 2nd order, default), "lie" (linearly implicit
    # Euler, 1st order, about half the cost) or "rk4" (explicit; needs dt <~ 1e-5 with this friction)
    integrator: str = "ros2"
    # rad, |pitch| beyond which ZYX Euler angles are considered singular: the
    # rollout stops there and raises ModelError.
    pitch_limit_rad: float = Field(math.radians(85.0), gt=0, lt=math.pi / 2)
    gait: TrotGaitConfig = TrotGaitConfig()
    transition: TransitionConfig = TransitionConfig()
    # m/s, cruise speed v_f written to the cost table.  Not from the ROM (which
    # has no aerodynamic drag): engineering estimate, the planner's default.
    flight_speed_mps: float = Field(1.0, gt=0)

    @field_validator("inertia_kgm2")
    @classmethod
    def _inertia_physical(cls, v: Vec3) -> Vec3:
        a, b, c = v
        if min(v) <= 0:
            raise ValueError(f"every principal inertia must be > 0, got {list(v)}")
        if a + b < c or b + c < a or a + c < b:
            raise ValueError(f"principal inertias {list(v)} violate the triangle inequality")
        return v

    @field_validator("integrator")
    @classmethod
    def _known_integrator(cls, v: str) -> str:
        if v not in ("ros2", "lie", "rk4"):
            raise ValueError(f"integrator must be 'ros2', 'lie' or 'rk4', got {v!r}")
        return v

    @model_validator(mode="after")
    def _lengths(self) -> "ModelConfig":
        if not self.leg_length_min_m < self.stand_leg_length_m < self.leg_length_max_m:
            raise ValueError(
                f"need leg_length_min_m < stand_leg_length_m < leg_length_max_m, got "
                f"{self.leg_length_min_m}, {self.stand_leg_length_m}, {self.leg_length_max_m}"
            )
        for i, (hip, skid) in enumerate(zip(self.hips_m, self.skids_m)):
            if skid[2] >= 0:
                raise ValueError(f"skids_m[{i}] must be below the COM (z < 0), got {skid[2]}")
        if self.transition.crouch_leg_length_m >= -max(s[2] for s in self.skids_m) + min(h[2] for h in self.hips_m):
            raise ValueError("transition.crouch_leg_length_m must be shorter than the hip height over the skids")
        return self
