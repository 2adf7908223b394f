# The lander and the planet as data (paper Table 1, Table 3; the rest: docs/assumptions.md).
# Lengths m, masses kg, forces N, moments N m, angles deg where the key says _deg.
format_version: 1
planet:
  gravity: 3.72                  # m/s^2, Mars (Section 3.1)
mass:
  main_body: 876.0               # Table 3
  gear_total: 10.5               # Table 3, per landing gear
  footpad_point: 4.0             # of gear_total, moving with the footpad (pad + primary strut + ball joints)
  buffer_rod_tip_inertia: 0.30   # kg m^2, outer rod link + upper primary strut about the rod joint
  inertia_diag: [420.0, 420.0, 600.0]  # kg m^2, main body + rigid gear parts about the body CoM (body x, y, z)
  # m, body frame, shift of the main-body CoM from the body datum. z = 0.50 m reads Table 3's H_cm = 0.879 m
  # above the nozzle-exit plane, not the soles (the gear unchanged): the calibration's choice on the
  # thrusters-on arm, docs/fidelity.md; [0, 0, 0] is the earlier reading (H_cm above the soles)
  com_offset: [0.0, 0.0, 0.50]
geometry:
  footpad_spacing: 2.23          # m, adjacent footpads (Table 3)
  com_height: 0.879              # m, whole-lander CoM above the footpad soles, standing (Table 3)
  footpad_area: 0.0314           # m^2, maximum contact area (Table 3): disc of radius 0.1 m
  leg_azimuth_deg: [0.0, 90.0, 180.0, 270.0]   # legs on +x_B, +y_B, -x_B, -y_B
  buffer_rod_root: [1.00, 0.10]  # (radial, z) m, body frame, where the rod is fixed to the body
  buffer_rod_link1: 0.15         # m, root to the pseudo-rigid-body revolute joint
  buffer_rod_link2: 0.45         # m, revolute joint to the universal joint of the primary strut
  secondary_attach: [0.80, -0.30, 0.55]  # (radial, z, tangential half spread) m, universal joints on the body
  nozzle_exit: [0.0, 0.0, 0.50]  # (x, y, height above the footpad soles) m, standing
  nozzle_radius: 0.20            # m, exit radius used for the clearance H
secondary_strut:                 # Eq. 1, Fig. 4 (our curve; the paper's data is not in our copy)
  stroke_mm: [0.0, 0.5, 2.0, 5.0, 15.0, 40.0, 80.0, 100.0, 130.0]
  force_kN:  [0.0, 3.6, 6.0, 6.7, 7.2, 7.8, 9.0, 10.8, 24.0]
  structural_damping_ratio: 0.05
  rigid: false                   # true holds the cushion elastic (no crush), for checks
  # N/m, the cushion bottoms out at the last stroke point (130 mm): D_S stops there and an elastic
  # stop of this stiffness (the primary strut's stand-in value) takes the load; 0 = the curve
  # extrapolated along its last slope, as before issue 14 (a real strut has an end)
  end_stop_stiffness: 2.0e7
buffer_rod:                      # pseudo-rigid-body model, Fig. 5-6 (our curves)
  angle_deg:  [0.0, 0.25, 1.0, 2.0, 4.0, 8.0, 15.0, 30.0, 45.0]
  moment_kNm: [0.0, 2.5, 3.6, 4.0, 4.5, 5.2, 6.0, 7.5, 10.0]
  shift_mm:   [0.0, 0.0, -0.1, -0.3, -1.2, -4.8, -16.0, -60.0, -130.0]
  reverse_yield_fraction: 1.0    # reverse bending yields at this fraction of the first curve point
  damping_ratio: 0.2             # structural damping of the rod link, of critical
  rigid: false                   # true holds the rod elastic (no yield), for checks
primary_strut:
  stiffness: 2.0e7               # N/m, numerical stand-in for the rigid strut
  damping_ratio: 0.1
contact:                         # Eq. 2, Table 1
  K: 4.88e7                      # N m^-eps
  eps: 3.43
  mu: 0.41
  C_n: 3.6e5                     # N s/m
  c_t: 4.72e6                    # N s/m^2
  damping_ramp_depth: 0.001      # m, C_n ramps in over this penetration (IMPACT-style)
  friction_smoothing_speed: 0.01 # m/s, friction mu F_n v/sqrt(v^2 + v0^2)
  disc_rings: 2                  # sample rings over the footpad disc (1 + 6 + 12 points)
  # the nozzle-exit disc (centre + 8 rim points, H_min's) touches the ground with this law, the
  # weights of one footpad (false: it passes through rocks, as before issue 14; H_min < 0 in
  # 10 of the 3000 landings of the 2 x 1500 campaign)
  nozzle_contact: true
main_engine:
  thrust_to_weight: 1.0          # before touchdown, of the whole lander's weight (constant-velocity descent)
  shutdown_delay: 0.10           # s, contact sensing to valve command
  tailoff_time: 0.10             # s, linear thrust decay after the delay
  axis: [0.0, 0.0, 1.0]          # body frame, thrust direction on the lander
thrusters:                       # Fig. 2 (our layout), positions in the control frame C, m
  upper_height: 0.55             # z of A1, A2 above the body CoM
  bottom_height: -0.25           # z of B1..B8
  pair_half_spread: 0.30         # offset of the two thrusters of a B pair along their lever line
  window: 2.0                    # s of activity after main-engine cut-off (Section 3.5)
  # which way the B thrusters push (ground | couple | up; the same Eq. 4 torque about the CoM):
  # couple = one of each pair pushes down on the lifting side, its partner up on the other side
  # (Eq. 4's |T|/2L2: two thrusters at arm L2, no net force). Issue 14's thrusters-on likelihood
  # prefers it to ground by 4.1 log units at 600 samples (docs/fidelity.md, session 4)
  b_push: couple
criteria:                        # Section 6.1
  l_min: 0.050                   # m, > this
  h_min: 0.200                   # m, > this
  alpha_e_max_deg: 30.0          # < this
  d_s_max: 0.100                 # m, < this
  a_max: 150.0                   # m/s^2, < this
  psi_deg: 20.0                  # < this
  tipped_deg: 60.0               # a body tilt beyond this ends the sample as overturned
  # readings of Section 6.1 (docs/fidelity.md has the evidence for each)
  psi_plane: terrain_fit         # terrain_fit (1.7 m least-squares plane) | horizontal | footpads
  h_min_window: null             # null = over the whole run | s after first contact
  a_max_kind: kinematic          # kinematic | accelerometer (|a - g|)
  nozzle_counts_as_failure: false  # Table 6's other failures (0.5 %) are Section 6.2's psi failures (0.5 %), not the 0.6 % H_min < 200 mm
sim:
  dt: 1.0e-3                     # s, physics step after the impact (stiff-implicit gear, docs/model.md)
  dt_impact: 5.0e-5              # s, physics step from t = 0 to impact_window after first contact
  impact_window: 0.5             # s
  integrator: stiff_implicit     # gear update after the impact: explicit | stiff_implicit (issue 13)
  impact_friction: lagged        # soil friction on the fine step: lagged | implicit (measured, off: docs/performance.md)
  contact_power: table           # delta^eps of Eq. 2: pow | table (16385 points, docs/performance.md)
  recontact_hold: 0.2            # s on dt_impact after a footpad fell (off the ground) or a strut crushed ...
  recontact_speed: 0.05          # m/s ... faster than this (a new impact, or the impact goes on)
  # session 7, measured and off (docs/performance.md, "The fine steps, session 7"): the rest of the
  # window past impact_fine_window (s; null: none) and the holds on recontact_dt (s; 0: dt_impact)
  # with recontact_integrator / recontact_friction (explicit | stiff_implicit, lagged | implicit); a
  # strut crushing (sink_fine: or a footpad sinking) faster than recontact_speed back on dt_impact
  # for crush_fine_hold s
  impact_fine_window: null
  recontact_dt: 0.0
  recontact_integrator: explicit
  recontact_friction: lagged
  crush_fine_hold: 0.0
  sink_fine: false
  # session 8 (docs/performance.md, "The fine step, session 8"): the explicit-gear steps as
  # euler (kick, then drift: the session-7 stepping) | verlet (drift half a step, forces there, kick,
  # drift half a step) | sdirk2 (session 9, "The fine kick, session 9": verlet with the forces at
  # extrapolated mid-step velocities and the pads' soil damping by a two-stage L-stable SDIRK kick);
  # sdirk2w (session 10, "The fine step, session 10": sdirk2 with the gear's stiff modes implicit in the stages);
  # recontact_tol (m/s; 0: off): the bound on the recontact step's estimated
  # local error of the body's velocity; above it the recontact holds go back on dt_impact
  fine_scheme: euler
  # sdirk2 / sdirk2w only: the footpads' velocity for the mid-step forces: extrapolated (session 9) |
  # limited (minmod of the last two steps' slopes) | start (session 12, "The fine step, session 12 (kern12)") |
  # limited2 (minmod of the last slope and twice the older) | vanleer (session 13, "... session 13 (kern13)")
  fine_pad_velocity: extrapolated
  recontact_tol: 0.0
  # s, one step after the thruster window while the body moves slower than settled_speed (m/s,
  # rad/s): the creep on the soil, linearly implicit in the body velocity too (docs/model.md);
  # the whole number of output_dt that fits in it (below two output steps: no settled step)
  dt_settled: 0.005
  settled_speed: 0.05
  control_period: 0.01           # s, GNC rate 100 Hz (a whole number of steps)
  output_dt: 0.001               # s, the paper's output step
  t_end: 10.0                    # s (Section 3.6)
  initial_clearance: 0.02        # m, lowest footpad point above the ground at t = 0
  rest_speed: 0.02               # m/s and rad/s below which the lander is at rest
  rest_time: 0.3                 # s spent below rest_speed to be at rest
  stop_at_rest: false            # end a sample early once at rest, after the thruster window
