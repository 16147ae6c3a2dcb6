"""Flight controller: allocation from the ROM, polyline reference, hover and a short flight."""

import numpy as np
import pytest

from mmplan.config_model import ModelConfig
from mmplan.config_sim import SimulationConfig
from mmplan.sim.control_fly import FlightController, FlightReference, PolylineReference, allocation_matrix, corner_lateral_accel_mps2, uav_joints
from mmplan.sim.rom_params import NX
from mmplan.sim.tracking import build_rom


@pytest.fixture(scope="module")
def rom():
    return build_rom(ModelConfig(), SimulationConfig(), ((0.0, (-20.0, -20.0, 20.0, 20.0)),))


def test_allocation_matrix_is_a_quadrotor(rom):
    A = allocation_matrix(rom, uav_joints(np.pi / 2, rom.cfg.transition.flight_leg_length_m))
    assert np.allclose(A[0], 1.0, atol=1e-6)  # every rotor lifts along body z
    assert np.allclose(A[1], [0.3, -0.3, 0.3, -0.3], atol=1e-3)  # roll arm: hip y + leg length
    assert np.allclose(A[2], [-0.175, -0.175, 0.175, 0.175], atol=1e-3)  # pitch arm: hip x
    k = rom.cfg.rotor.torque_per_thrust_m
    assert np.allclose(np.abs(A[3]), k, atol=1e-6) and abs(A[3].sum()) < 1e-9  # CW/CCW pairs cancel
    assert abs(np.linalg.det(A)) > 1e-6


def test_polyline_reference_stops_at_the_end_within_speed():
    ref = PolylineReference([np.zeros(3), [2.0, 0, 0], [2.0, 2.0, 0]], 1.0, 1.0, 3.0)
    speeds = []
    for _ in range(2000):
        p, v, _ = ref.advance(0.01)
        speeds.append(np.linalg.norm(v))
    assert ref.done and np.allclose(p, [2.0, 2.0, 0.0])
    assert max(speeds) <= 1.0 + 1e-9 and speeds[-1] == 0.0


def test_flies_to_a_point_and_hovers_at_momentum_theory_power(rom):
    cfg = SimulationConfig()
    q = uav_joints(np.pi / 2, rom.cfg.transition.flight_leg_length_m)
    fc = FlightController(rom, cfg.fly, q)
    dt = 1.0 / cfg.control_rate_Hz
    n = int(round(dt / rom.dt))
    x = np.zeros(NX)
    x[2] = 1.0
    ref = PolylineReference([x[:3].copy(), [1.5, 0.5, 1.5]], 1.0, 0.8, corner_lateral_accel_mps2(cfg.fly, rom.gravity_mps2))
    err, E, t = 0.0, 0.0, 0.0
    while t < 5.0:
        p, v, _ = ref.advance(dt)
        T = fc.thrusts(x, FlightReference(p, v, np.zeros(3), 0.5))
        x, e = rom.advance_with_energy(x, np.concatenate([q, np.zeros(12), T]), n)
        t += dt
        err = max(err, float(np.linalg.norm(x[:3] - p)))
        if t > 4.0:
            E += e[2]
    assert np.linalg.norm(x[:3] - [1.5, 0.5, 1.5]) < 0.03
    assert abs(x[5] - 0.5) < 0.02  # yaw from the rotors' reaction torques
    assert err < 0.3
    hover_W = 4 * float(rom.rotor_power_W(rom.hover_thrust_N()))
    assert E / 1.0 == pytest.approx(hover_W, rel=0.05)


def _fly_reference(rom, cfg, ref):
    """Track ``ref`` from hover at its start with the state machine's feed-forward (the reference's
    velocity differences); (farthest distance from the polyline [m], rotor energy [J], seconds)."""
    q = uav_joints(np.pi / 2, rom.cfg.transition.flight_leg_length_m)
    fc = FlightController(rom, cfg.fly, q)
    dt = 1.0 / cfg.control_rate_Hz
    n = int(round(dt / rom.dt))
    x = np.zeros(NX)
    x[:3] = ref.points[0]
    a, d = ref.points[:-1], np.diff(ref.points, axis=0)
    v_prev, off, E, t = np.zeros(3), 0.0, 0.0, 0.0
    while not ref.done:
        p, v, _ = ref.advance(dt)
        T = fc.thrusts(x, FlightReference(p, v, (v - v_prev) / dt, 0.0))
        v_prev = v
        x, e = rom.advance_with_energy(x, np.concatenate([q, np.zeros(12), T]), n)
        t += dt
        E += e[2]
        s = np.clip(np.einsum("ij,ij->i", x[:3] - a, d) / np.einsum("ij,ij->i", d, d), 0.0, 1.0)
        off = max(off, float(np.min(np.linalg.norm(x[:3] - a - s[:, None] * d, axis=1))))
    return off, E, t


def test_a_finely_rounded_corner_is_flown_close_to_the_polyline_in_the_time_the_costs_price(rom):
    """A 90 degree turn rounded by 12 chords of 2 cm (radius 0.15 m): without the lateral bound the
    reference takes it at 0.97 m/s (6 m/s^2 of centripetal acceleration, beyond the tilt-limited 3.6)
    and the body swings 0.34 m wide; with it, about as close as around a sharp 90 degree corner (0.10 m),
    in the reference's time as priced, at about hover power."""
    from mmplan.costs.energy import profile_time_s

    cfg = SimulationConfig()
    arc = [[1.5 + 0.15 * np.sin(a), 0.15 - 0.15 * np.cos(a), 1.0] for a in np.linspace(0.0, np.pi / 2, 13)]
    pts = np.array([[0.0, 0.0, 1.0]] + arc + [[1.65, 1.65, 1.0]])
    a_lat = corner_lateral_accel_mps2(cfg.fly, rom.gravity_mps2)
    off_free, _, _ = _fly_reference(rom, cfg, PolylineReference(pts, 1.0, cfg.fly.accel_mps2, None))
    off, E, t = _fly_reference(rom, cfg, PolylineReference(pts, 1.0, cfg.fly.accel_mps2, a_lat))
    assert off_free > 0.3 and off < 0.1
    assert t == pytest.approx(profile_time_s(pts, 1.0, cfg.fly.accel_mps2, 0.25, a_lat), abs=0.02)  # the stepped reference (test_energy_terms)
    hover_W = 4 * float(rom.rotor_power_W(rom.hover_thrust_N()))
    assert E / t == pytest.approx(hover_W, rel=0.05)
