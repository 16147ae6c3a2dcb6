"""Planner energy costs computed from the reduced-order model (paper section III-B).

``calibrate_costs(model)`` runs the ROM (``mmplan.sim.rom``) through

* a steady closed-loop trot at the walking speed: ``P_j`` integrated over a
  steady window gives the walking power (W) and the cost of walking
  ``C_w = int P_j dt / distance`` (J/m);
* the legged->aerial and aerial->legged transformation sequences
  (``sim/gait.py``): ``C_t = int P_j dt`` over each (J) and their durations;
* a hover with a PD attitude/altitude controller: the mean momentum-theory
  rotor power is ``P_f`` (W);

and returns a :class:`CalibrationReport` whose first fields are exactly the
keys of ``mmplan.config.CostConfig``.  ``P_j`` and the rotor power are those
of the power model's kind (``calibrate_costs(..., power_model)``, default
``CostConfig().power_model``: the paper's positive mechanical joint work and
rotor shaft power; ``electrical`` adds gearbox, copper and drive losses, see
``sim/power_model.py``).  The cruise speed
``v_f`` is not a ROM output (the model has no aerodynamic drag): it is copied
from ``ModelConfig.flight_speed_mps``.

``write_cost_table`` writes those keys and the power model as YAML (the planner's default cost
table, ``mmplan/data/cost_table.yaml``); ``format_report`` explains every
number; ``run_calibration`` does all three for the CLI.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Optional, Union

import numpy as np
import yaml

from mmplan.config_model import ModelConfig
from mmplan.config_power import PowerModelConfig
from mmplan.errors import ConfigError, ModelError
from mmplan.fileio import write_text_atomic
from mmplan.sim import gait as gaits
from mmplan.sim import power_model as pm
from mmplan.sim.rom import ReducedOrderModel
from mmplan.sim.rom_params import E

COST_KEYS = (
    "mass_kg",
    "gravity_mps2",
    "walk_speed_mps",
    "walk_power_W",
    "flight_speed_mps",
    "hover_power_W",
    "transition_time_s",
    "transition_power_W",
    "source",
)
import mmplan as _mmplan

DEFAULT_TABLE = Path(_mmplan.__file__).resolve().parent / "data" / "cost_table.yaml"


@dataclass(frozen=True)
class WalkResult:
    speed_mps: float  # mean speed over the measuring window
    power_W: float  # mean joint power of the power model's kind (mechanical: positive work)
    net_power_W: float  # mean net joint power (negative work recovered)
    cost_J_per_m: float  # C_w
    window_s: tuple[float, float]
    distance_m: float
    max_tilt_rad: float


@dataclass(frozen=True)
class TransitionResult:
    to_air: bool
    duration_s: float
    energy_J: float  # joint energy of the power model's kind (mechanical: positive joint work)
    net_energy_J: float
    final_height_m: float


@dataclass(frozen=True)
class HoverResult:
    power_W: float  # mean rotor power over the run (the power model's kind)
    ideal_power_W: float  # 4 * P(m g / 4), momentum theory at exact balance (same kind)
    duration_s: float
    final_tilt_rad: float
    height_error_m: float


@dataclass(frozen=True)
class CalibrationReport:
    """Values for ``CostConfig`` plus how each was obtained."""

    mass_kg: float
    gravity_mps2: float
    walk_speed_mps: float
    walk_power_W: float
    flight_speed_mps: float
    hover_power_W: float
    transition_time_s: float
    transition_power_W: float
    source: str
    walk: WalkResult
    to_air: TransitionResult
    to_ground: TransitionResult
    hover: HoverResult
    power_model: PowerModelConfig  # what the joint and rotor energies above integrate
    explanation: dict[str, str] = field(default_factory=dict)

    @property
    def cost_of_walking_J_per_m(self) -> float:
        """C_w = P_j / v."""
        return self.walk_power_W / self.walk_speed_mps

    @property
    def transition_cost_J(self) -> float:
        """C_t = P_t t_t, the mean of the two sequences."""
        return self.transition_power_W * self.transition_time_s

    def cost_values(self) -> dict:
        """The CostConfig keys and values."""
        return {k: getattr(self, k) for k in COST_KEYS}


def calibrate_walk(rom: ReducedOrderModel, model: ModelConfig) -> WalkResult:
    """Steady trot: mean joint power and C_w over the last ``measure_s`` seconds."""
    g = model.gait
    start = g.settle_s + g.ramp_s + 2 * g.period_s  # two cycles at full speed before measuring
    duration = start + g.measure_s
    x0 = rom.standing_state(g.body_height_m)[0]
    ro = rom.trot_rollout(x0, g, duration)
    t = ro.t_s
    k0 = int(np.searchsorted(t, start - 1e-9))
    window = slice(k0, len(t) - 1)
    energy = ro.energy_J[window].sum(axis=0)
    j_col = rom.energy_columns[0]
    dt_window = t[-1] - t[k0]
    dist = float(np.hypot(*(ro.x[-1, 0:2] - ro.x[k0, 0:2])))
    tilt = float(np.abs(ro.x[:, 3:5]).max())
    if dist <= 0.2 * g.speed_mps * dt_window or tilt > 0.5:
        raise ModelError(
            f"trot calibration failed: {dist:.3f} m in {dt_window:.2f} s (expected about {g.speed_mps * dt_window:.2f} m), max tilt {tilt:.2f} rad"
        )
    return WalkResult(
        speed_mps=dist / dt_window,
        power_W=float(energy[j_col] / dt_window),
        net_power_W=float(energy[E.joint_net] / dt_window),
        cost_J_per_m=float(energy[j_col] / dist),
        window_s=(float(t[k0]), float(t[-1])),
        distance_m=dist,
        max_tilt_rad=tilt,
    )


def calibrate_transition(rom: ReducedOrderModel, model: ModelConfig, to_air: bool) -> TransitionResult:
    """One transformation sequence from rest; its joint energy (the power model's kind)."""
    c = model.transition
    sched = gaits.transition_schedule(rom, c, to_air)
    x0 = rom.standing_state()[0] if to_air else gaits.resting_on_skids_state(rom)
    ro = rom.rollout(x0, sched.U, sched.steps_per_input(rom.dt))
    e = ro.energy_J.sum(axis=0)
    return TransitionResult(
        to_air=to_air,
        duration_s=float(ro.t_s[-1] - ro.t_s[0]),
        energy_J=float(e[rom.energy_columns[0]]),
        net_energy_J=float(e[E.joint_net]),
        final_height_m=float(ro.x[-1, 2]),
    )


def calibrate_hover(rom: ReducedOrderModel, model: ModelConfig) -> HoverResult:
    """Hover under the PD law of ``sim/gait.py`` from a tilted start; mean rotor power."""
    h = model.hover
    q = gaits.aerial_joints(rom, model.transition.flight_leg_length_m)
    u = np.concatenate([q, np.zeros(12), np.zeros(4)])
    x = np.zeros(12)
    x[2] = h.height_m
    x[3] = h.initial_tilt_rad
    x[4] = -0.5 * h.initial_tilt_rad
    n = int(round(h.control_period_s / rom.dt))
    if n < 1 or abs(n * rom.dt - h.control_period_s) > 1e-9:
        raise ModelError(f"hover control period {h.control_period_s} s is not a multiple of dt = {rom.dt} s")
    thr_body = (rom.outputs(np.zeros(12), u)["thruster_W"])  # body frame at the identity pose
    periods = int(round(h.duration_s / h.control_period_s))
    e_thrust = 0.0
    for _ in range(periods):
        u[24:28] = gaits.hover_thrusts_N(rom, h, x, h.height_m, thr_body)
        x, e = rom.advance_with_energy(x, u, n)
        e_thrust += float(e[rom.energy_columns[1]])
    duration = periods * n * rom.dt
    ideal = float(pm.rotor_power_W(np.full(4, rom.hover_thrust_N()), rom.power_model, model))
    return HoverResult(
        power_W=e_thrust / duration,
        ideal_power_W=ideal,
        duration_s=duration,
        final_tilt_rad=float(np.abs(x[3:5]).max()),
        height_error_m=float(x[2] - h.height_m),
    )


_JOINT_POWER_TEXT = {
    "mechanical": "positive joint power sum_k max(tau_k qdot_k, 0)",
    "electrical": "electrical joint power (sim/power_model.py: gearbox, copper loss (tau_out/(k_t N eta_g))^2 R, regeneration)",
}
_ROTOR_POWER_TEXT = {
    "mechanical": "momentum-theory rotor power sum T_i^1.5 / (FM sqrt(2 rho A))",
    "electrical": "electrical rotor power sum T_i^1.5 / (FM sqrt(2 rho A)) / (eta_motor eta_ESC)",
}


def calibrate_costs(model: ModelConfig, surfaces=None, power_model: Optional[PowerModelConfig] = None) -> CalibrationReport:
    """Run walk, both transformations and hover in the ROM; return the cost values and their story.

    ``power_model``: which energies the costs integrate (default ``CostConfig().power_model``, via the ROM).
    """
    if not isinstance(model, ModelConfig):
        raise ConfigError(f"calibrate_costs needs a ModelConfig, got {type(model).__name__}")
    rom = ReducedOrderModel(model, power_model=power_model) if surfaces is None else ReducedOrderModel(model, surfaces, power_model)
    kind = rom.power_model.kind
    walk = calibrate_walk(rom, model)
    up = calibrate_transition(rom, model, to_air=True)
    down = calibrate_transition(rom, model, to_air=False)
    hov = calibrate_hover(rom, model)
    t_t = 0.5 * (up.duration_s + down.duration_s)
    p_t = (up.energy_J + down.energy_J) / (up.duration_s + down.duration_s)
    g, r = model.gait, model.rotor
    source = (
        "calibrated from the reduced-order model: "
        f"trot {g.speed_mps} m/s (C_w {walk.cost_J_per_m:.2f} J/m), "
        f"transformations {up.energy_J:.2f} J + {down.energy_J:.2f} J, "
        f"hover {hov.power_W:.1f} W (FM {r.figure_of_merit}, {4} x {r.diameter_m} m rotors), dt {model.dt_s} s"
    )
    if kind != "mechanical":  # the mechanical source string is the packaged table's, unchanged
        source += f", {kind} power model"
    explanation = {
        "mass_kg": f"ModelConfig.mass_kg = {model.mass_kg} kg (body mass of the public Husky MATLAB model; legs massless).",
        "gravity_mps2": f"ModelConfig.gravity_mps2 = {model.gravity_mps2} m/s^2.",
        "walk_speed_mps": (
            f"mean speed of the closed-loop trot (period {g.period_s} s, duty {g.duty_factor}, commanded {g.speed_mps} m/s) "
            f"over t = {walk.window_s[0]:.2f}-{walk.window_s[1]:.2f} s: {walk.distance_m:.3f} m travelled."
        ),
        "walk_power_W": (
            f"mean {_JOINT_POWER_TEXT[kind]} over the same window (tau = -J^T f of the massless legs; "
            f"negative work lost). Net mechanical power with negative work recovered would be {walk.net_power_W:.2f} W. "
            f"C_w = P_j / v = {walk.cost_J_per_m:.2f} J/m; max body tilt {walk.max_tilt_rad:.3f} rad."
        ),
        "flight_speed_mps": (
            f"ModelConfig.flight_speed_mps = {model.flight_speed_mps} m/s (engineering estimate; the ROM has no drag, "
            "so forward flight costs the hover power)."
        ),
        "hover_power_W": (
            f"mean {_ROTOR_POWER_TEXT[kind]} over a {hov.duration_s:.1f} s hover at "
            f"{model.hover.height_m} m under a PD attitude/altitude law, starting tilted by {model.hover.initial_tilt_rad} rad; "
            f"exact balance would need {hov.ideal_power_W:.1f} W."
        ),
        "transition_time_s": (
            f"mean duration of the legged->aerial ({up.duration_s:.2f} s) and aerial->legged ({down.duration_s:.2f} s) sequences: "
            "crouch onto the skids, swing the legs out to phi = +-90 deg, extend (and the reverse, ending standing up)."
        ),
        "transition_power_W": (
            f"(E_up + E_down) / (t_up + t_down) with joint energy ({kind}) E_up = {up.energy_J:.2f} J, E_down = {down.energy_J:.2f} J, "
            f"so C_t = P_t t_t = {p_t * t_t:.2f} J per transformation. The massless legs make reorientation itself free: "
            "the energy is lifting and lowering the body."
        ),
        "source": "this calibration.",
    }
    return CalibrationReport(
        mass_kg=float(model.mass_kg),
        gravity_mps2=float(model.gravity_mps2),
        walk_speed_mps=float(walk.speed_mps),
        walk_power_W=float(walk.power_W),
        flight_speed_mps=float(model.flight_speed_mps),
        hover_power_W=float(hov.power_W),
        transition_time_s=float(t_t),
        transition_power_W=float(p_t),
        source=source,
        walk=walk,
        to_air=up,
        to_ground=down,
        hover=hov,
        power_model=rom.power_model,
        explanation=explanation,
    )


def _round(v: float) -> float:
    return float(f"{v:.6g}")


def write_cost_table(report: CalibrationReport, path: Union[str, Path]) -> Path:
    """Write the CostConfig keys (the power model included) as YAML; returns the path."""
    path = Path(path)
    values = {k: (_round(v) if isinstance(v, float) else v) for k, v in report.cost_values().items()}
    values["power_model"] = report.power_model.model_dump(mode="json")  # a table is only valid with the power it integrated
    path.parent.mkdir(parents=True, exist_ok=True)
    header = "# Planner energy costs calibrated from the reduced-order model (mmplan costs calibrate).\n"
    return write_text_atomic(path, header + yaml.safe_dump(values, sort_keys=False, width=1000))


def format_report(report: CalibrationReport) -> str:
    """Human-readable account of every number."""
    lines = ["Cost calibration from the reduced-order model", ""]
    units = {
        "mass_kg": "kg",
        "gravity_mps2": "m/s^2",
        "walk_speed_mps": "m/s",
        "walk_power_W": "W",
        "flight_speed_mps": "m/s",
        "hover_power_W": "W",
        "transition_time_s": "s",
        "transition_power_W": "W",
    }
    for k in COST_KEYS:
        if k == "source":
            continue
        lines.append(f"{k:20s} = {getattr(report, k):10.4g} {units[k]}")
        lines.append(f"    {report.explanation.get(k, '')}")
    lines += [
        "",
        f"C_w (cost of walking)   = {report.cost_of_walking_J_per_m:.3f} J/m",
        f"C_t (per transformation) = {report.transition_cost_J:.3f} J",
        f"P_f (hover)             = {report.hover_power_W:.1f} W",
        f"power model: {report.power_model.kind} (costs.power_model; written into the table)",
        f"source: {report.source}",
    ]
    return "\n".join(lines)


def run_calibration(
    model: ModelConfig, out_path: Optional[Union[str, Path]] = None, power_model: Optional[PowerModelConfig] = None
) -> CalibrationReport:
    """Calibrate, write the table (default ``mmplan/data/cost_table.yaml``) and return the report."""
    report = calibrate_costs(model, power_model=power_model)
    write_cost_table(report, DEFAULT_TABLE if out_path is None else out_path)
    return report


if __name__ == "__main__":  # pragma: no cover - convenience for `python -m mmplan.costs.calibrate`
    rep = run_calibration(ModelConfig())
    print(format_report(rep))
