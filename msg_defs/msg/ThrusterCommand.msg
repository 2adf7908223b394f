# Thrust command of the ten attitude-control thrusters (paper Fig. 2, Eq. 4).
# header.stamp: stamp of the LanderState / Imu sample this command answers (lockstep).
# header.frame_id: "base_link" (body frame B, REP-103: z on the symmetry axis, up).
std_msgs/Header header

# Counter of commands from this publisher, starting at 0, +1 per command.
uint64 sequence

# Thrust magnitude of each thruster, N, each >= 0.
# Order: A1, A2, B1, B2, B3, B4, B5, B6, B7, B8 (indices 0..9).
float64[10] thrust
