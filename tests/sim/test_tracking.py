"""Closed-loop tracking: waypoint handling, geometry checks, and one short walk-fly-land-walk run."""

import json

import numpy as np
import pytest

from mmplan.config import experiment_from_dict
from mmplan.costs.energy import EnergyModel
from mmplan.errors import ConfigError
from mmplan.modes import Mode
from mmplan.sim.frames import obb_aabb_penetration_m, rot_z
from mmplan.sim.state_machine import checked_waypoints, segments_of, waypoints_from_records
from mmplan.sim.tracking import PlannedPath, simulate_experiment, surfaces_of_world
from mmplan.sim.transform import aerial_to_legged, fly_configuration, legged_to_aerial


def test_waypoints_from_dicts_and_segments():
    wps = waypoints_from_records(
        [
            {"position": [0, 0, 0], "yaw": 0.0, "mode": "walk"},
            {"position": [1, 0, 0], "yaw": 0.0, "mode": Mode.WALK},
            {"position": [2, 0, 1], "yaw": 0.0, "mode": "fly"},
            {"position": [3, 0, 0], "yaw": 0.0, "mode": "walk"},
            {"position": [4, 0, 0], "yaw": 0.0, "mode": "walk"},
        ]
    )
    segs = segments_of(wps)
    assert [s.mode for s in segs] == [Mode.WALK, Mode.FLY, Mode.WALK]
    assert len(segs[1].points) == 3 and segs[1].end_mode is Mode.WALK
    with pytest.raises(ConfigError, match=r"waypoints\[1\]"):
        waypoints_from_records([{"position": [0, 0, 0], "yaw": 0, "mode": "walk"}, {"position": [1, 0], "yaw": 0, "mode": "walk"}])
    with pytest.raises(ConfigError, match="at least 2"):
        waypoints_from_records([{"position": [0, 0, 0], "yaw": 0, "mode": "walk"}])


def test_the_tracker_takes_typed_waypoints_only():
    """Plan records are converted once, at the boundary; the state machine refuses anything else."""
    records = [{"position": [0, 0, 0], "mode": "walk"}, {"position": [1, 0, 0], "mode": "walk"}]
    with pytest.raises(ConfigError, match=r"waypoints\[0\]: expected a SimWaypoint, got dict"):
        checked_waypoints(records)
    typed = waypoints_from_records(records)
    assert checked_waypoints(typed) == typed and typed[0].yaw == 0.0
    with pytest.raises(ConfigError, match=r"waypoints\[1\]: expected a mapping"):
        waypoints_from_records([records[0], typed[1]])


def test_box_penetration_sat():
    box_c, box_h = np.array([[2.0, 0.0, 0.5]]), np.array([[0.5, 0.5, 0.5]])
    half = np.array([0.3, 0.2, 0.2])
    assert obb_aabb_penetration_m(np.array([1.3, 0.0, 0.5]), half, np.eye(3), box_c, box_h)[0] == pytest.approx(0.1)
    assert obb_aabb_penetration_m(np.array([0.9, 0.0, 0.5]), half, np.eye(3), box_c, box_h)[0] < 0
    # rotated by 90°: the 0.3 half-length now points along y, the x half-extent is 0.2
    assert obb_aabb_penetration_m(np.array([1.35, 0.0, 0.5]), half, rot_z(np.pi / 2), box_c, box_h)[0] == pytest.approx(0.05)


def test_transform_routines_end_in_the_right_configuration():
    from mmplan.config_model import ModelConfig
    from mmplan.sim.rom import ReducedOrderModel

    rom = ReducedOrderModel(ModelConfig())
    _, u = rom.standing_state()
    up = legged_to_aerial(rom, u[:12], np.pi / 2)
    q_end, qd_end, name = up.at(up.duration_s + 1.0)
    assert np.allclose(q_end, fly_configuration(rom, np.pi / 2)) and np.allclose(qd_end, 0)
    q_mid, _, name = up.at(rom.cfg.transition.crouch_s * 0.999)
    assert name == "crouch"
    # crouch raises the feet straight up in the body frame: x, y fixed
    assert np.allclose(rom.foot_body(q_mid)[:, :2], rom.foot_body(u[:12])[:, :2], atol=1e-9)
    down = aerial_to_legged(rom, q_end, 0.35)
    q_stand, _, _ = down.at(down.duration_s)
    feet = rom.foot_body(q_stand)
    assert np.allclose(feet[:, :2], rom.hips_body[:, :2], atol=1e-9) and np.all(feet[:, 2] < -0.35)
    assert up.duration_s == pytest.approx(down.duration_s)


@pytest.fixture(scope="module")
def small_run(tmp_path_factory):
    exp = experiment_from_dict(
        {
            "world": {
                "bounds": {"min": [0, 0, 0], "max": [6, 4, 3]},
                "boxes": [
                    {"name": "low wall", "center": [1.6, 2.0, 0.15], "size": [0.3, 4.0, 0.3]},
                    {"name": "platform", "center": [3.3, 2.0, 0.15], "size": [1.6, 1.6, 0.3], "walkable": True},
                ],
            },
            "start": {"position": [0.6, 2.0, 0.0], "mode": "walk"},
            "goal": {"position": [3.5, 2.0, 0.3], "mode": "walk"},
        },
        "small",
    )
    waypoints = waypoints_from_records(
        [
            {"position": [0.6, 2.0, 0.0], "yaw": 0.0, "mode": "walk"},
            {"position": [0.9, 2.0, 0.0], "yaw": 0.0, "mode": "walk"},
            {"position": [1.6, 2.0, 0.8], "yaw": 0.0, "mode": "fly"},
            {"position": [3.1, 2.0, 0.3], "yaw": 0.0, "mode": "walk"},
            {"position": [3.5, 2.0, 0.3], "yaw": 0.0, "mode": "walk"},
        ]
    )
    plan = PlannedPath(tuple(waypoints), 2000.0, {}, 2, EnergyModel.from_config(exp.costs).to_dict())
    out = tmp_path_factory.mktemp("sim")
    return exp, simulate_experiment(exp, plan, out, progress=False), out


def test_small_mission_reaches_goal_through_every_phase(small_run):
    exp, rep, out = small_run
    assert rep.reached, rep.message
    assert rep.goal_error_m < 0.3
    assert rep.phases == ["walk", "to_air", "fly", "land", "to_ground", "walk"]
    assert rep.transitions_simulated == 2 == rep.transitions_planned
    assert rep.collision["collision_steps"] == 0
    # friction: with the RG every walking stance foot stays inside its pyramid (tolerance cone_tolerance_N)
    assert rep.friction["gait_violations"] == 0 and rep.friction["gait_stance_samples"] > 1000
    assert rep.friction["walk_max_slip_mps"] < exp.simulation.slip_speed_mps
    # energy: within the stated band of the plan priced at the flight controller's profile
    budget = rep.energy_budget
    assert budget["within_band"], rep.energy_explanation
    assert budget["simulated_J"] == pytest.approx(rep.energy_J, rel=1e-9)
    # the calibrated plan prices the flight controller's own reference
    assert budget["flight_s"]["profile"] == pytest.approx(budget["flight_s"]["planned"], rel=1e-12)
    # flight costs the calibrated flight power (rotors and hips) over the time flown: the speed ramps and
    # the tilt add a few per cent, hence 5 %; landing ramps the thrust off, so it costs at most that power
    hover_W = exp.costs.hover_power_W
    traj = np.load(out / "trajectory.npz")
    names = list(traj["phase_names"])
    seconds = {p: float(np.sum(traj["phase"] == names.index(p))) / exp.simulation.record_rate_Hz for p in ("fly", "land")}
    assert seconds["fly"] > 3.0
    assert rep.energy_by_phase_J["fly"] == pytest.approx(hover_W * seconds["fly"], rel=0.05)
    assert 0.0 < rep.energy_by_phase_J["land"] <= 1.05 * hover_W * seconds["land"]
    assert surfaces_of_world(exp.world)[1][0] == pytest.approx(0.3)


def test_small_mission_reports_both_power_models(small_run):
    """The default (costs.power_model) is the electrical model; it costs more than the mechanical one, joints and rotors alike."""
    exp, rep, out = small_run
    both = rep.energy_by_power_model
    assert rep.power_model == exp.costs.power_model.kind == "electrical"
    assert rep.energy_J == pytest.approx(both["electrical_J"], rel=1e-9)
    assert both["mechanical_J"] == pytest.approx(both["mechanical"]["joints_J"] + both["mechanical"]["rotors_J"], rel=1e-12)
    assert both["electrical_J"] == pytest.approx(both["electrical"]["joints_J"] + both["electrical"]["rotors_J"], rel=1e-12)
    drive = exp.costs.power_model.rotor_drive.drive_efficiency
    assert both["electrical"]["rotors_J"] == pytest.approx(both["mechanical"]["rotors_J"] / drive, rel=1e-9)
    # copper losses: holding the body up and the hips holding the thrust moment cost far more than the positive work
    assert both["electrical"]["joints_J"] > 5 * both["mechanical"]["joints_J"] > 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["energy_by_power_model"] == both and summary["power_model"] == "electrical"  # JSON keeps floats exactly


def test_the_electrical_kind_integrates_the_electrical_columns_of_the_same_run():
    """costs.power_model.kind selects the energy, never the motion: same states, more energy, standing included."""
    from mmplan.config_model import ModelConfig
    from mmplan.config_power import PowerModelConfig
    from mmplan.config_sim import SimulationConfig
    from mmplan.sim.rom_params import E
    from mmplan.sim.tracking import build_rom, track_path

    cfg = SimulationConfig()
    wps = waypoints_from_records([{"position": [0.0, 0.0, 0.0], "yaw": 0.0, "mode": "walk"}, {"position": [0.4, 0.0, 0.0], "yaw": 0.0, "mode": "walk"}])
    surfaces = ((0.0, (-5.0, -5.0, 5.0, 5.0)),)
    runs = {}
    for kind in ("mechanical", "electrical"):
        rom = build_rom(ModelConfig(), cfg, surfaces, PowerModelConfig(kind=kind))
        runs[kind], _ = track_path(rom, cfg, wps, max_time_s=2.0, progress=False)
    m, e = runs["mechanical"], runs["electrical"]
    np.testing.assert_array_equal(m.x, e.x)
    np.testing.assert_array_equal(m.stats.energy_columns_J, e.stats.energy_columns_J)
    assert e.stats.energy_J > 5 * m.stats.energy_J > 0
    assert np.all(e.joint_power_W > 1.0)  # copper loss at every sample, standing or walking
    assert e.stats.energy_J == pytest.approx(e.stats.energy_columns_J[E.joint_electrical] + e.stats.energy_columns_J[E.rotor_electrical], rel=1e-9)


def test_small_mission_writes_trajectory_summary_and_figures(small_run):
    _, rep, out = small_run
    data = np.load(out / "trajectory.npz")
    for key in ("t_s", "x", "phase", "mode", "grf_N", "thrust_N", "energy_J", "cone_margin_N", "phase_names"):
        assert key in data
    assert data["x"].shape[1] == 12 and data["grf_N"].shape[1:] == (4, 3)
    assert np.all(np.diff(data["energy_J"]) >= -1e-9)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["reached"] is True and summary["planned_energy_J"] == 2000.0
    for name in ("trajectory_3d", "states", "friction", "energy"):
        assert (out / f"{name}.png").stat().st_size > 10_000


def test_compiled_loop_matches_the_reference_python_loop():
    """The compiled control loop (generated C, blocks of periods) against the reference Python loop
    (one period at a time, numpy controllers, forward-difference RG Jacobian) on a short
    walk, take-off and flight: same phases, same states within 1 mm / 1 mrad, same checks."""
    from mmplan.config_model import ModelConfig
    from mmplan.config_sim import SimulationConfig
    from mmplan.sim.tracking import build_rom, track_path

    cfg = SimulationConfig()
    wps = waypoints_from_records(
        [
            {"position": [0.0, 0.0, 0.0], "yaw": 0.0, "mode": "walk"},
            {"position": [0.3, 0.1, 0.0], "yaw": 0.0, "mode": "walk"},
            {"position": [1.0, 0.1, 0.5], "yaw": 0.0, "mode": "fly"},
            {"position": [1.6, 0.1, 0.0], "yaw": 0.0, "mode": "walk"},
        ]
    )
    surfaces = ((0.0, (-5.0, -5.0, 5.0, 5.0)),)
    runs = {}
    for compiled in (True, False):
        rom = build_rom(ModelConfig(), cfg, surfaces)
        runs[compiled], _ = track_path(rom, cfg, wps, max_time_s=8.0, compiled=compiled)
    c, r = runs[True], runs[False]
    assert c.stats.phases == r.stats.phases == ["walk", "to_air", "fly"]
    assert c.t_s.shape == r.t_s.shape and np.allclose(c.t_s, r.t_s)
    assert np.max(np.abs(c.x[:, 0:3] - r.x[:, 0:3])) < 1e-3 and np.max(np.abs(c.x[:, 3:6] - r.x[:, 3:6])) < 1e-3
    assert c.stats.energy_J == pytest.approx(r.stats.energy_J, rel=1e-3)
    for name in ("walk_stance_samples", "gait_stance_samples", "gait_violations", "all_stance_samples", "walk_slip_samples", "control_steps"):
        assert getattr(c.stats, name) == getattr(r.stats, name), name
    assert c.stats.walk_max_slip_mps == pytest.approx(r.stats.walk_max_slip_mps, rel=0.01, abs=1e-4)
    assert c.stats.gait_min_margin_N == pytest.approx(r.stats.gait_min_margin_N, rel=0.01, abs=1e-3)


@pytest.mark.parametrize("contact, touchdown", [("regularised", "clearance"), ("bristle", "soft")])
def test_compiled_and_reference_loops_agree_walking_onto_a_wet_patch(contact, touchdown):
    """The same cross-check on a walk from the ground onto a wet patch (mu_c 0.17, the lowest
    walkable row of simulation.walk.friction_gait: a slower trot; each foot's pyramid its own
    surface's): the compiled block picks each period's speed and pyramids as the Python controller
    does, with either touchdown (simulation.walk.touchdown: the default soft one with the bristle
    feet it is built for, and the clearance one with the regularised feet)."""
    from mmplan.config_model import GroundConfig, ModelConfig
    from mmplan.config_sim import SimulationConfig
    from mmplan.sim.tracking import build_rom, track_path

    cfg = SimulationConfig(walk={"touchdown": touchdown})
    model = ModelConfig(ground=GroundConfig(foot_contact=contact))
    wps = waypoints_from_records([{"position": [0.0, 0.0, 0.0], "yaw": 0.0, "mode": "walk"}, {"position": [1.6, 0.0, 0.0], "yaw": 0.0, "mode": "walk"}])
    surfaces = ((0.0, (-5.0, -5.0, 5.0, 5.0)), (0.0, (0.6, -5.0, 5.0, 5.0)))
    friction = ((0.6, 0.54), (0.19, 0.17))
    runs = {}
    for compiled in (True, False):
        rom = build_rom(model, cfg, surfaces, friction=friction)
        runs[compiled], _ = track_path(rom, cfg, wps, max_time_s=12.0, compiled=compiled)
    c, r = runs[True], runs[False]
    assert c.stats.done and r.stats.done
    assert c.t_s.shape == r.t_s.shape and np.max(np.abs(c.x[:, 0:3] - r.x[:, 0:3])) < 1e-3
    speed = np.hypot(c.x[:, 6], c.x[:, 7])
    on_patch = (c.x[:, 0] > 1.0) & (c.x[:, 0] < 1.3)
    assert speed[on_patch].max() < 0.21  # the wet floor's trot, 0.2 m/s, not the ground's 0.3 (friction_gait)
    assert speed[(c.x[:, 0] > 0.3) & (c.x[:, 0] < 0.4)].max() > 0.25  # still the full trot on the ground
    assert c.stats.walk_slip_samples == r.stats.walk_slip_samples
    # the paths differ by far under a millimetre, which moves a foot's load across contact_force_N
    # a period earlier or later in 2 of 8,776 samples; with the soft touchdown, whose landing waits
    # for contact, it also moves the goal one control period (the compiled block and the compiled
    # controller run period by period agree to 1e-6 m and in every count)
    slack = 0 if touchdown == "clearance" else 1
    assert c.stats.gait_violations == r.stats.gait_violations
    assert abs(c.stats.control_steps - r.stats.control_steps) <= slack
    assert abs(c.stats.gait_stance_samples - r.stats.gait_stance_samples) <= 5
    assert c.stats.gait_min_margin_N == pytest.approx(r.stats.gait_min_margin_N, abs=2e-3 if touchdown == "clearance" else 1e-2)
    if touchdown == "soft":
        # with the bristles the walk holds the pyramid (1 mN) from standing, onto the wet floor and
        # through the stop (issue 14 item 1)
        assert c.stats.gait_violations == 0 and c.stats.walk_max_slip_mps <= cfg.slip_speed_mps
        assert (contact, touchdown) == (ModelConfig().ground.foot_contact, SimulationConfig().walk.touchdown)  # the defaults


def test_the_compiled_walking_block_runs_the_soft_touchdown_as_the_controller_does(monkeypatch):
    """The compiled walking block (sim.control_compiled.walk_period_sx) against the same compiled
    controller run period by period from Python (the block switched off): the soft touchdown's
    landing and load rates are the block's state too, so the two runs agree to rounding.  The walk
    trots onto a mu_c 0.2 patch at the full 0.3 m/s (friction_gait) and brakes there for the goal at
    simulation.walk.brake_mps2 (the block's final-target deceleration): braking at the speed ramp's
    0.3 m/s^2 there left the pyramid 8 times (docs/simulation.md)."""
    from mmplan.config_model import GroundConfig, ModelConfig
    from mmplan.config_sim import SimulationConfig
    from mmplan.sim.control_walk import WalkController
    from mmplan.sim.tracking import build_rom, track_path

    cfg = SimulationConfig(walk={"touchdown": "soft"})
    model = ModelConfig(ground=GroundConfig(foot_contact="bristle"))
    wps = waypoints_from_records([{"position": [0.0, 0.0, 0.0], "yaw": 0.0, "mode": "walk"}, {"position": [1.6, 0.0, 0.0], "yaw": 0.0, "mode": "walk"}])
    surfaces = ((0.0, (-5.0, -5.0, 5.0, 5.0)), (0.0, (0.6, -5.0, 5.0, 5.0)))
    friction = ((0.6, 0.54), (0.25, 0.2))
    block, _ = track_path(build_rom(model, cfg, surfaces, friction=friction), cfg, wps, max_time_s=12.0, compiled=True)
    monkeypatch.setattr(WalkController, "block_ready", lambda self: False)
    periods, _ = track_path(build_rom(model, cfg, surfaces, friction=friction), cfg, wps, max_time_s=12.0, compiled=True)
    assert block.stats.done and periods.stats.done and block.x.shape == periods.x.shape
    assert np.max(np.abs(block.x[:, 0:6] - periods.x[:, 0:6])) < 1e-5
    for name in ("gait_violations", "walk_slip_samples", "control_steps", "gait_stance_samples"):
        assert getattr(block.stats, name) == getattr(periods.stats, name), name
    assert block.stats.gait_violations == 0 and block.stats.walk_max_slip_mps <= cfg.slip_speed_mps
    # the stop: no faster than braking at brake_mps2 to 0.5 tolerance short of the goal allows (plus the
    # trot's ripple), and at that rate, not slower
    speed = np.hypot(block.x[:, 6], block.x[:, 7])
    to_go = 1.6 - block.x[:, 0]
    tol = 0.6 * cfg.goal_tolerance_m
    profile = np.sqrt(2.0 * cfg.walk.brake_mps2 * np.maximum(to_go - 0.5 * tol, 0.0))
    braking = (to_go > tol) & (profile < 0.25)
    assert braking.sum() > 50 and np.all(speed[braking] < profile[braking] + 0.03)
    assert np.mean(speed[braking] / profile[braking]) > 0.9  # 1.00 here; braking at 0.1 m/s^2 gives 0.82, at 0.3 the bound above fails by 0.095


def test_both_walking_controllers_cap_the_turn_at_the_friction_gaits_rate_for_the_surface(monkeypatch):
    """A walk whose target lies 0.29 rad off the heading (walked through, not turned in place): the
    heading correction (1.5/s x 0.29 rad) is capped at the friction_gait row's turn rate of the
    surface under the feet, 0.15 rad/s on mu_c 0.17, by the compiled block as by the Python command
    (the block switched off); on mu_c 0.54 the same walk turns at over twice that."""
    from mmplan.config_model import ModelConfig
    from mmplan.config_sim import SimulationConfig
    from mmplan.sim.control_walk import WalkController
    from mmplan.sim.tracking import build_rom, track_path

    cfg, model = SimulationConfig(), ModelConfig()
    wps = waypoints_from_records([{"position": [0.0, 0.0, 0.0], "yaw": 0.0, "mode": "walk"}, {"position": [1.5, 0.45, 0.0], "yaw": 0.0, "mode": "walk"}])
    surfaces = ((0.0, (-5.0, -5.0, 5.0, 5.0)),)
    cycle = int(round(cfg.walk.gait_period_s * cfg.record_rate_Hz))

    def turn_rate(rec):  # over a gait cycle: the trot rocks the heading within one
        return np.max(np.abs(rec.x[cycle:, 5] - rec.x[:-cycle, 5])) / cfg.walk.gait_period_s

    wet = lambda: build_rom(model, cfg, surfaces, friction=((0.19, 0.17),))  # noqa: E731
    block, _ = track_path(wet(), cfg, wps, max_time_s=20.0, compiled=True)
    dry, _ = track_path(build_rom(model, cfg, surfaces), cfg, wps, max_time_s=20.0, compiled=True)
    monkeypatch.setattr(WalkController, "block_ready", lambda self: False)
    periods, _ = track_path(wet(), cfg, wps, max_time_s=20.0, compiled=True)
    assert block.stats.done and periods.stats.done and dry.stats.done
    assert block.x.shape == periods.x.shape and np.max(np.abs(block.x[:, 0:6] - periods.x[:, 0:6])) < 1e-5
    cap = cfg.walk.gait_at(0.17).yaw_rate_radps
    assert cap == 0.15 and turn_rate(block) < cap + 0.02
    assert turn_rate(dry) > 2 * cap


def test_costs_for_another_robot_are_refused_before_anything_is_written(small_run, tmp_path):
    exp, _, _ = small_run
    heavier = exp.model_copy(update={"model": exp.model.model_copy(update={"mass_kg": 5.0})})
    plan = PlannedPath(tuple(waypoints_from_records([{"position": [0.6, 2.0, 0.0], "mode": "walk"}, {"position": [0.9, 2.0, 0.0], "mode": "walk"}])), 1.0, {}, 0, {})
    with pytest.raises(ConfigError, match=r"costs.mass_kg = 4.4 but model.mass_kg = 5.0"):
        simulate_experiment(heavier, plan, tmp_path / "out", progress=False)
    assert not (tmp_path / "out").exists()


def test_transform_routines_evaluated_in_blocks_equal_one_time_at_a_time():
    from mmplan.config_model import ModelConfig
    from mmplan.sim.rom import ReducedOrderModel

    rom = ReducedOrderModel(ModelConfig())
    _, u = rom.standing_state()
    for routine in (legged_to_aerial(rom, u[:12], np.pi / 2), aerial_to_legged(rom, fly_configuration(rom, np.pi / 2), 0.35)):
        ts = np.linspace(-0.1, routine.duration_s + 0.2, 501)
        q, qd = routine.at_many(ts)
        one = [routine.at(t) for t in ts]
        assert np.array_equal(q, np.array([a for a, _, _ in one])) and np.array_equal(qd, np.array([b for _, b, _ in one]))


def test_progress_without_a_terminal_is_a_line_every_few_seconds(monkeypatch, capsys):
    """stderr redirected (as under pytest): no bar, but a line every PROGRESS_EVERY_S of wall time."""
    from mmplan.config_model import ModelConfig
    from mmplan.config_sim import SimulationConfig
    from mmplan.sim import tracking

    monkeypatch.setattr(tracking, "PROGRESS_EVERY_S", 0.0)
    cfg = SimulationConfig()
    rom = tracking.build_rom(ModelConfig(), cfg, ((0.0, (-5.0, -5.0, 5.0, 5.0)),))
    wps = waypoints_from_records([{"position": [0.0, 0.0, 0.0], "yaw": 0.0, "mode": "walk"}, {"position": [0.5, 0.0, 0.0], "yaw": 0.0, "mode": "walk"}])
    tracking.track_path(rom, cfg, wps, progress=True, max_time_s=1.0)
    err = capsys.readouterr().err
    assert "simulated" in err and "s wall" in err and "\r" not in err
