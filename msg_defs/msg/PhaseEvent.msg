# A transition of the landing sequence, published once when it happens.
# header.stamp: simulation time of the event; header.frame_id: "world".
std_msgs/Header header

uint8 FIRST_CONTACT=1           # first footpad touches the ground
uint8 SHUTDOWN_COMMAND=2        # main-engine shutdown commanded (after the detection delay)
uint8 ENGINE_OFF=3              # main-engine thrust has reached zero
uint8 THRUSTERS_WINDOW_OVER=4   # the 2 s attitude-thruster window after cut-off has ended
uint8 AT_REST=5                 # the lander has come to rest
uint8 ABORTED=6                 # the run stopped early (diverged state, timeout, ...)
uint8 event

# Human-readable detail (e.g. which leg touched first, why a run aborted).
string description
