# The six stability observations of one landing (paper Section 6.1) and the verdict.
# header.stamp: simulation time at which they were evaluated; header.frame_id: "world".
std_msgs/Header header

float64 l_min         # minimum stability distance L_min, m (CoM projection to support-polygon edge)
float64 h_min         # minimum nozzle-to-ground clearance H_min, m
float64 alpha_e_max   # maximum buffer-rod rotation angle alpha_Emax, rad
float64 d_s_max       # maximum secondary-strut stroke D_Smax, m
float64 a_max         # maximum CoM acceleration A_max, m/s^2 (gravity excluded)
float64 psi           # final attitude angle psi (tilt of the body z axis from world z), rad

bool stable           # true when every criterion is met
# One of: none, overturning, nozzle_clearance, buffer_rod, strut_stroke, acceleration, attitude
string failure_kind
