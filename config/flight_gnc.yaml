# Flight-like attitude GNC (mars_lander_gnc.flight): fixed-rate loop, quaternion attitude error,
# PD torque command, on/off valves with a minimum impulse bit and pulse-width modulation.
# Loaded into mars_lander_gnc.flight.FlightGncConfig (frozen, extra fields refused).
control_rate_hz: 50.0             # fixed loop rate; must not exceed the Imu rate (100 Hz by default)
pwm_resolution_s: 0.001           # valve timing quantum; the period must be a whole number of it
min_on_time_s: 0.002              # minimum impulse bit, as the shortest valve opening
kp_nm_per_rad: [1000.0, 700.0, 700.0]     # PD attitude gains on X_c, Y_c, Z_c (the paper's a, b, b per rad)
kd_nms_per_rad: [1500.0, 1000.0, 1000.0]  # PD rate gains on X_c, Y_c, Z_c (the paper's k1, k2, k2 per rad)
f_m1_n: 20.0                      # thrust of A1, A2 when the valve is open (paper F_M1)
f_m2_n: 200.0                     # thrust of B1..B8 when the valve is open (paper F_M2)
l1_m: 1.21                        # arm of A1, A2 about X_c (paper L1)
l2_m: 1.15                        # arm of each B thruster about Y_c, Z_c (paper L2)
yaw_reference_deg: 0.0            # reference heading: level, rotated this much about the vertical
window_s: 2.0                     # thrusters work for 2 s after main-engine shutdown (Section 3.5)
