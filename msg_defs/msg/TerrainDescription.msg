# Description of the terrain the terrain node serves (world frame W, ENU, z up).
# header.frame_id: "world".
std_msgs/Header header

string preset          # name of the terrain preset (config), empty if custom
uint64 seed            # random seed the terrain was generated with

float64 length_x       # extent of the terrain along world x, m
float64 length_y       # extent of the terrain along world y, m

float64 slope_alpha    # datum-plane slope angle alpha_s, rad
float64 slope_beta     # azimuth of steepest descent beta_s, rad (from +x towards +y)

# Craters (paper Eq. 10-11): centre x, y and diameter, m, world frame.
float64[] crater_x
float64[] crater_y
float64[] crater_d

# Rocks (paper Eq. 12): centre x, y and diameter, m, world frame.
float64[] rock_x
float64[] rock_y
float64[] rock_d

# Where the terrain came from (e.g. "generated", a file path).
string source
