# Planner energy costs calibrated on the tracking stack (mmplan costs calibrate).
mass_kg: 4.4
gravity_mps2: 9.81
walk_speed_mps: 0.3
walk_power_W: 30.9634
flight_speed_mps: 1.0
hover_power_W: 916.123
transition_time_s: 3.605
transition_power_W: 10.3157
climb_J_per_m: 7.2504
takeoff_J: 91.2543
landing_J: 1008.63
walk_run_J: 24.1017
turn_J_per_rad: 50.4577
turn_in_place_rad: 0.35
flight_profile:
  accel_mps2: 0.8
  takeoff_height_m: 0.3
  approach_height_m: 0.3
  corner_min_frac: 0.25
  lateral_accel_mps2: 1.7904647671432325
  yaw_rate_radps: 0.5
source: 'calibrated on the tracking stack (electrical power): walk 103.21 J/m at 0.3 m/s + 24.1 J a segment, turn 50.5 J/rad, flight 916.1 W along the controller''s reference at 1.0 m/s, take-off 128.4 J, landing 1045.8 J, climb 7.3 J/m, dt 0.00025 s'
power_model:
  kind: electrical
  joint:
    torque_constant_Nm_per_A: 0.0067
    gear_ratio: 353.5
    winding_resistance_ohm: 5.2
    gear_efficiency: 0.75
    regeneration_efficiency: 0.0
  rotor_drive:
    motor_efficiency: 0.8
    esc_efficiency: 0.95
