# Full state of the lander at one control instant.
# World frame W: ENU, z up (REP-103), header.frame_id = "world".
# Body frame B: x = paper Y_m, y = paper Z_m, z = paper X_m (symmetry axis, up),
# origin at the main body's centre of mass.
std_msgs/Header header

# Counter of states from the dynamics node, starting at 0, +1 per control period.
uint64 sequence

# Pose of B in W: position of the main body's CoM, m (world); orientation body->world
# quaternion (x, y, z, w).
geometry_msgs/Pose pose

# twist.linear: CoM velocity, m/s, expressed in the world frame.
# twist.angular: body angular velocity, rad/s, expressed in the body frame.
geometry_msgs/Twist twist

# Kinematic CoM acceleration of the main body, m/s^2, world frame: net force / mass,
# gravity included (0 at rest, (0, 0, -g) in free fall); the accelerometer reading
# (specific force) is this minus gravity, and is what /lander/imu carries, in the body frame.
geometry_msgs/Vector3 accel

# Crush stroke of the secondary struts, m (>= 0 = compressed), leg-major:
# [leg1 s1, leg1 s2, leg2 s1, leg2 s2, leg3 s1, leg3 s2, leg4 s1, leg4 s2].
# Legs 1..4 at body azimuth 0, 90, 180, 270 deg (+x_B, +y_B, -x_B, -y_B).
float64[8] strut_stroke

# Buffer-rod rotation angle alpha_e per leg (legs 1..4), rad.
float64[4] buffer_rod_angle

# Buffer-rod axial shift per leg (legs 1..4), m.
float64[4] buffer_rod_shift

# Footpad centre positions per leg (legs 1..4), m, world frame.
geometry_msgs/Point[4] footpad_position

# Ground contact force on each footpad (legs 1..4), N, world frame (zero when not in contact).
geometry_msgs/Vector3[4] footpad_force

# Main-engine thrust magnitude, N (along +z_B).
float64 main_engine_thrust

# Thrust actually applied by each attitude thruster, N, order A1, A2, B1..B8.
float64[10] applied_thrust

# Landing phase.
uint8 DESCENT=0
uint8 CONTACT=1
uint8 SHUTDOWN_COMMANDED=2
uint8 ENGINE_OFF=3
uint8 THRUSTERS_DONE=4
uint8 AT_REST=5
uint8 phase
