# Planner energy costs calibrated from the reduced-order model (mmplan costs calibrate).
mass_kg: 4.4
gravity_mps2: 9.81
walk_speed_mps: 0.292385
walk_power_W: 2.70851
flight_speed_mps: 1.0
hover_power_W: 670.798
transition_time_s: 3.6
transition_power_W: 1.43535
source: 'calibrated from the reduced-order model: trot 0.3 m/s (C_w 9.26 J/m), transformations 0.00 J + 10.33 J, hover 670.8 W (FM 0.6, 4 x 0.254 m rotors), dt 0.00025 s'
