# Attitude-control law of the paper (Dong et al. 2022, Section 3.5, Eq. 3-4, Table 2).
# Loaded into mars_lander_gnc.law.PaperGains (frozen, extra fields refused).
#
# Table 2 prints the gains per degree. It writes a, b in 'N/(deg)' and k1, k2 in 'Ns/(deg)';
# since T in Eq. 3 is a torque, we read them as N m/deg and N m s/deg
# (17.45 N m/deg = 1000 N m/rad, 12.21 N m/deg = 699.6 N m/rad,
#  26.18 N m s/deg = 1500 N m s/rad, 17.45 N m s/deg = 1000 N m s/rad).
a_nm_per_deg: 17.45       # Eq. 3, T_X attitude gain
b_nm_per_deg: 12.21       # Eq. 3, T_Y and T_Z attitude gain
k1_nms_per_deg: 26.18     # Eq. 3, T_X rate-damping gain
k2_nms_per_deg: 17.45     # Eq. 3, T_Y and T_Z rate-damping gain
f_m1_n: 20.0              # Eq. 4, maximum thrust of A1, A2
f_m2_n: 200.0             # Eq. 4, maximum thrust of B1..B8
l1_m: 1.21                # Eq. 4, force arm of A1, A2 about X_c
l2_m: 1.15                # Eq. 4, force arm of each B thruster about Y_c / Z_c
window_s: 2.0             # Section 3.5: thrusters work for 2 s after main-engine shutdown
control_rate_hz: 100.0    # control loop rate (the contract's default period 0.01 s)
