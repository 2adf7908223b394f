# Footpad touchdown switches of a flight lander (one per leg), sampled by the flight computer.
# header.stamp: sample time on the flight computer's clock; header.frame_id: "base_link".
std_msgs/Header header

# True while the footpad switch of leg i (legs 1..4 at body azimuth 0, 90, 180, 270 deg) is closed.
bool[4] contact
