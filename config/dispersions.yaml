# Touchdown-condition dispersions of the Monte Carlo campaign (Section 6.2).
# The paper's Table 5 is missing from our copy: beta_v is uniform and the rest normal, as the
# paper says; the numbers are ours, chosen from the design capability of legged Mars landers
# (reasons inline, and in docs/assumptions.md "Campaign and dispersions").
# Units are those of the condition: m/s (v_h, v_x, v_x > 0 downwards), deg, deg/s.
v_h:
  dist: normal
  mean: 0.5
  sigma: 0.2
  clip_min: 0.0
  reason: >-
    horizontal speed at touchdown; legged Mars landers are designed for under about 1 m/s
    (Phoenix, InSight, Tianwen-1 class), reached here at 2.5 sigma; the paper's drop tests
    (0.99, 1.29 m/s, Table 4) are its severe cases. A negative draw is clipped to 0
    (0.6 % of draws; beta_v already covers every direction). Calibration kept 0.5: 0.9 m/s
    raised D_Smax 1.5x and the failure rate without moving L_min.
beta_v_deg:
  dist: uniform
  low: 0.0
  high: 360.0
  reason: horizontal-velocity azimuth, no preferred direction (Section 6.2 says uniform).
v_x:
  dist: normal
  mean: 1.8
  sigma: 0.25
  reason: >-
    vertical speed at the first footpad contact in shutdown-at-touchdown mode (constant-velocity
    terminal descent, typically 1.5-2.5 m/s for legged landers; Phoenix and InSight about
    2.4 m/s). 1.8 m/s is the calibrated mean (grid v_x 1.8/2.1/2.4 x v_h 0.5/0.9 at 100 samples,
    docs/campaign.md): it brings the medians of alpha_Emax and D_Smax to the paper's; 3 sigma
    (2.55 m/s) stays below the paper's drop-test speeds 2.86-3.01 m/s.
theta_z_deg:
  dist: normal
  mean: 0.0
  sigma: 1.5
  reason: tilt about paper Z; terminal-descent attitude hold keeps tilts within about 5 deg (3 sigma 4.5 deg).
theta_x_deg:
  dist: normal
  mean: 0.0
  sigma: 3.0
  reason: >-
    rotation about the vertical (paper X) of the control frame; Eq. 3's ideal is 0. Yaw hardly
    matters to stability here because beta_v and the sites are uniform; a loose 3 deg.
theta_y_deg:
  dist: normal
  mean: 0.0
  sigma: 1.5
  reason: tilt about paper Y; as theta_z.
omega_x_dps:
  dist: normal
  mean: 0.0
  sigma: 1.0
  reason: body rates at touchdown under attitude hold, a few deg/s at most (3 sigma 3 deg/s).
omega_y_dps:
  dist: normal
  mean: 0.0
  sigma: 1.0
  reason: as omega_x.
omega_z_dps:
  dist: normal
  mean: 0.0
  sigma: 1.0
  reason: as omega_x.
