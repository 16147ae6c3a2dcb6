# Planner energy costs calibrated on the tracking stack (mmplan costs calibrate).
mass_kg: 4.4
gravity_mps2: 9.81
walk_speed_mps: 0.3
walk_power_W: 29.238
flight_speed_mps: 1.0
hover_power_W: 916.115
transition_time_s: 3.605
transition_power_W: 10.1245
climb_J_per_m: 7.24857
takeoff_J: 98.0417
landing_J: 1009.21
walk_run_J: 24.0251
turn_J_per_rad: 47.0102
turn_in_place_rad: 0.35
flight_profile:
  accel_mps2: 0.8
  takeoff_height_m: 0.3
  approach_height_m: 0.3
  corner_min_frac: 0.25
  lateral_accel_mps2: 1.7904647671432325
  yaw_rate_radps: 0.5
source: 'calibrated on the tracking stack (electrical power): walk 97.46 J/m at 0.3 m/s + 24.0 J a segment, turn 47.0 J/rad, flight 916.1 W along the controller''s reference at 1.0 m/s, take-off 134.5 J, landing 1045.7 J, climb 7.2 J/m, dt 0.00025 s'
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
