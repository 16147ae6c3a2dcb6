"""Parameters of the power model: what the battery pays for joint torques and rotor thrust.

Frozen, strict, finite, bounded models; units are SI and named in the field
comments together with where each number comes from.  The equations are in
``mmplan.sim.power_model`` and docs/power_model.md.

Joint actuators.  Husky Carbon's own joint actuators are not modelled (their
electrical data are not public as far as this project knows); instead every
one of the twelve joints is an actuator of the *class* a ~4.4 kg
legged-aerial robot uses: a Dynamixel-class smart servo, here the ROBOTIS
Dynamixel XM430-W350 at 12 V, whose e-manual (emanual.robotis.com, XM430-W350
specifications) gives: stall torque 4.1 N m at 2.3 A, no-load speed 46 rpm,
no-load current 0.12 A, gear ratio 353.5:1, mass 82 g.  The datasheet gives
neither k_t nor R, so they are *derived* from those four numbers (a DC-motor
model, an engineering derivation, not a datasheet value):

* R = V / I_stall = 12 / 2.3 = 5.2 Ohm (terminal resistance, driver included);
* k_e = k_t = (V - I_0 R) / (N omega_0) = (12 - 0.12 * 5.2) / (353.5 * 4.817 rad/s)
  = 6.7e-3 V s/rad = N m/A (motor side);
* eta_gear = tau_stall / (k_t N I_stall) = 4.1 / (6.7e-3 * 353.5 * 2.3) = 0.75
  (gear and bearing friction at stall).

With these the model's current at the datasheet stall torque is the datasheet
stall current.  In the ROM the leg length l is a prismatic coordinate; it is
driven by a knee actuator through a two-segment leg (thigh, shank), see
``mmplan.sim.power_model.knee_lever_sq_m2``.

Rotors.  Shaft power from momentum theory with a figure of merit
(``mmplan.config_model.RotorConfig`` owns FM, diameter and air density);
the electrical power divides it by motor and ESC efficiencies.
"""

from __future__ import annotations

from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator

PowerModelKind = Literal["electrical", "mechanical"]


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, strict=True, allow_inf_nan=False)


class JointActuatorConfig(_Model):
    """One joint actuator: brushed/BLDC motor behind a gearbox (all twelve joints alike)."""

    # N m/A, motor torque constant (= back-EMF constant in SI).  Derived from the
    # XM430-W350 no-load speed and current at 12 V (module docstring).
    torque_constant_Nm_per_A: float = Field(6.7e-3, gt=0, le=10.0)
    # -, motor turns per output turn.  XM430-W350 datasheet: 353.5:1.
    gear_ratio: float = Field(353.5, ge=1.0, le=10_000.0)
    # Ohm, winding (terminal) resistance.  Derived: 12 V / 2.3 A stall current (XM430-W350).
    winding_resistance_ohm: float = Field(5.2, gt=0, le=1_000.0)
    # -, output power / motor shaft power when driving.  Derived from the XM430-W350
    # stall torque and current (module docstring); spur gearboxes of this class are 0.6-0.9.
    gear_efficiency: float = Field(0.75, gt=0, le=1.0)
    # -, fraction of negative (braking) mechanical work returned to the battery.
    # Default 0: hobby-class servo drives do not regenerate (engineering choice,
    # conservative); 1 recovers all of it, minus nothing but the copper losses
    # (which are always paid).
    regeneration_efficiency: float = Field(0.0, ge=0, le=1.0)


class RotorDriveConfig(_Model):
    """Electric drive of one rotor: outrunner BLDC motor and its ESC."""

    # -, shaft power / electrical power into the motor at the hover operating point.
    # Engineering estimate: typical published range 0.75-0.85 for small hobby
    # outrunners near their design load.
    motor_efficiency: float = Field(0.8, gt=0, le=1.0)
    # -, motor power / battery power of the speed controller.  Engineering estimate:
    # typical range 0.90-0.97 for hobby ESCs at mid throttle.
    esc_efficiency: float = Field(0.95, gt=0, le=1.0)

    @property
    def drive_efficiency(self) -> float:
        """Shaft power / battery power of one rotor drive (motor times ESC)."""
        return self.motor_efficiency * self.esc_efficiency


class PowerModelConfig(_Model):
    """Which power the energy accounting integrates, and the actuator data it needs.

    ``electrical`` (default): battery power of the joints (mechanical power
    through the gearbox plus copper losses, negative work recovered with the
    regeneration efficiency) and of the rotors (shaft power over the drive
    efficiency).  ``mechanical``: the paper's setting, positive joint work
    sum_k max(tau_k qdot_k, 0) and rotor shaft power.

    A bare kind is accepted for the whole section, so YAML can say
    ``power_model: mechanical`` (default actuator data) or give the mapping.
    """

    kind: PowerModelKind = "electrical"
    joint: JointActuatorConfig = JointActuatorConfig()
    rotor_drive: RotorDriveConfig = RotorDriveConfig()

    @model_validator(mode="before")
    @classmethod
    def _kind_shortcut(cls, v: Any) -> Any:
        return {"kind": v} if isinstance(v, str) else v
