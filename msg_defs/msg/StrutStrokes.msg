# Crush strokes of the eight secondary struts, as measured by a drop-test rig's stroke sensors
# (one linear sensor per strut, sampled together by the rig's data-acquisition unit).
# header.stamp: sample time on the rig's clock; header.frame_id: "rig_daq".
std_msgs/Header header

# Crush stroke, m (>= 0 = compressed), leg-major:
# [leg1 s1, leg1 s2, leg2 s1, leg2 s2, leg3 s1, leg3 s2, leg4 s1, leg4 s2].
# Legs 1..4 at body azimuth 0, 90, 180, 270 deg (+x_B, +y_B, -x_B, -y_B).
# NaN marks a strut without a working sensor.
float64[8] stroke
