# Fidelity calibration design (issue 14; protocol and results in docs/fidelity.md).
# Loaded into mars_lander_sim.campaign.calibrate.Design (frozen, extra fields refused).
# Every reading of the paper that the issue names is an option here; the first option of each
# was the behaviour before issue 14 (the campaign now reads Eq. 10 as r < D/2 and does not
# count nozzle clearance; both options stay here). Lander keys are dotted config/lander.yaml fields, terrain keys fields
# of the terrain preset, dispersion keys '<field>.<mean|sigma>' of config/dispersions.yaml
# ('tilt.sigma' = theta_y and theta_z, 'rate.sigma' = the three body rates).
terrain_seed: 2022          # fixed before any fitting: the campaign's own seed (config/campaign.yaml)
samples: 100                # per candidate, thrusters-on arm (the fit); common random numbers
batch_size: 25
spread_seeds: [7, 99, 123, 456, 789]   # other Algorithm 1 fields, for the spread beside each number
readings:
  com_height:               # Table 3 H_cm = 0.879 m: above what?
    soles:
      lander: {mass.com_offset: [0.0, 0.0, 0.0]}
      reason: whole-lander CoM 0.879 m above the footpad soles, standing (the reading before session 4)
    nozzle_exit:
      lander: {geometry.com_height: 1.379}
      reason: >-
        H_cm measured from the lowest plane of the main body, the nozzle exit (0.50 m above the
        soles in our geometry): CoM 1.379 m above the soles, done by lengthening the legs
        (geometry.com_height moves the soles down from the body): the gear's kinematics change
    body_datum:
      lander: {mass.com_offset: [0.0, 0.0, 0.50]}
      reason: >-
        the same datum, done by moving the mass: the main-body CoM 0.50 m above the body frame's
        origin O_m (every hardpoint, the gear included, keeps its place on the body), so the whole
        lander's CoM stands about 1.38 m above the soles and the gear is unchanged (config since 428eb20)
  crater_extent:            # Eq. 10 printed for r < D (bowl and raised rim)
    D:
      terrain: {crater_extent: 1.0}
      reason: as printed
    D/2:
      terrain: {crater_extent: 0.5}
      reason: the bowl only (the profile crosses the datum at r = D/2); no rims, no ridges
  contact:                  # Table 1 units
    si:
      reason: K = 4.88e7 N m^-eps as printed (about 1 N at 6 mm; 41 mm static sinkage on Mars)
    mm:
      lander: {contact.K: 9.52e+17, contact.damping_ramp_depth: 1.0e-4}
      reason: >-
        an ADAMS-style model in mm: K = 4.88e7 N mm^-eps = 4.88e7 x 1000^3.43 N m^-eps
        (0.04 mm static sinkage), C_n kept in N s/m as printed, ramp 0.1 mm (ADAMS default)
  shutdown_delay:           # main-engine delay after first contact (not given)
    0.1s: {}
    0s:
      lander: {main_engine.shutdown_delay: 0.0}
      reason: valve command at first contact, thrust tail-off only
  # --- session 4: the thrusters' efficacy (Section 2, 3.5, Eq. 3-4, Table 2); the off arm does
  # not depend on any of these (the first option of each is config/lander.yaml's)
  b_push:                   # which way the B thrusters push (Section 2: "on the bottom of the main body")
    ground:
      reason: >-
        both thrusters of the firing pair push the lander down on the side that lifts (nozzles
        up); about the line of the two opposite footpads they add 2 F (L2 + 1.115 m)
    couple:
      lander: {thrusters.b_push: couple}
      reason: >-
        Eq. 4's |T|/2L2 read as a couple: one thruster pushes down on the lifting side, its
        partner up on the opposite side, at arm L2 each; torque 2 F L2, no net force
    up:
      lander: {thrusters.b_push: up}
      reason: >-
        nozzles pointing down under the bottom plane (the usual reading of "on the bottom"):
        both push up on the side that falls; same torque about the CoM, net force up, which
        about the line of the falling footpads nearly cancels it (1.15 m vs 1.115 m)
  eq3_reference:            # what theta of Eq. 3 is measured from
    world:
      reason: Section 3.1/3.5 as printed, O-XYZ (X against gravity), ideal theta = 0
    window_start:
      gnc: {reference: window_start}
      reason: the attitude at main-engine cut-off (hold the landed attitude, damp the rates)
    local_slope:
      gnc: {reference: local_slope}
      reason: the local slope at the site (1.7 m least-squares plane), the lander's rest attitude
  thruster_window:          # Section 3.5 "work for two seconds when the main engine has shut down"
    engine_off:
      reason: the 2 s open at the end of the tail-off (0.2 s after first contact), today
    touchdown:
      lander: {main_engine.shutdown_delay: 0.0, main_engine.tailoff_time: 0.0}
      gnc: {engine_profile: [0.10, 0.10]}
      reason: >-
        the 2 s open at first contact (the shutdown command is the touchdown signal); the
        engine keeps its 0.1 s delay and 0.1 s tail-off through an engine hook
  gear_unloading:           # the hop: how much the crushed strut and the bent rod spring back
    elastic_slope:
      reason: >-
        unloading along the elastic slope of the first curve point (strut 3.6 kN at 0.5 mm =
        7.2 MN/m, rod 2.5 kN m at 0.25 deg), today
    stiff10:
      lander:
        secondary_strut.stroke_mm: [0.0, 0.05, 2.0, 5.0, 15.0, 40.0, 80.0, 100.0, 130.0]
        buffer_rod.angle_deg: [0.0, 0.025, 1.0, 2.0, 4.0, 8.0, 15.0, 30.0, 45.0]
      reason: >-
        the elastic slopes x10 (first points at 0.05 mm and 0.025 deg): a tenth of the springback
        energy F^2/2k, towards Eq. 1's force "only when compressing" (no springback at all)
  # --- gear strength (issue 14, Figs. 4 and 6 missing; our curves, docs/assumptions.md): the
  # force/moment lists of config/lander.yaml (secondary_strut.force_kN, buffer_rod.moment_kNm)
  # multiplied by the factor, every point (stroke and angle lists kept, so the elastic slopes
  # scale too), written out in full; x1.0 = config's lists. Recompute if config's lists change.
  strut_scale:              # Fig. 4: the secondary strut's crush force
    x1.0:
      reason: config/lander.yaml's force_kN [0, 3.6, 6.0, 6.7, 7.2, 7.8, 9.0, 10.8, 24.0]
    x1.15:
      lander: {secondary_strut.force_kN: [0.0, 4.14, 6.9, 7.705, 8.28, 8.97, 10.35, 12.42, 27.6]}
      reason: config's force_kN x 1.15
    x1.3:
      lander: {secondary_strut.force_kN: [0.0, 4.68, 7.8, 8.71, 9.36, 10.14, 11.7, 14.04, 31.2]}
      reason: config's force_kN x 1.3 (the issue's probe)
  rod_scale:                # Fig. 6: the buffer rod's bending moment
    x1.0:
      reason: config/lander.yaml's moment_kNm [0, 2.5, 3.6, 4.0, 4.5, 5.2, 6.0, 7.5, 10.0]
    x1.15:
      lander: {buffer_rod.moment_kNm: [0.0, 2.875, 4.14, 4.6, 5.175, 5.98, 6.9, 8.625, 11.5]}
      reason: config's moment_kNm x 1.15
    x1.3:
      lander: {buffer_rod.moment_kNm: [0.0, 3.25, 4.68, 5.2, 5.85, 6.76, 7.8, 9.75, 13.0]}
      reason: config's moment_kNm x 1.3 (the issue's probe)
  unloading:                # the hop, the kernel's own switch (not the curves): unloading slope of
    # the crushed strut and the bent rod, x their curve's initial slope (the loading curves unchanged)
    x1:
      reason: >-
        springback along the curves' initial slopes (strut 7.2 MN/m, rod 573 kN m/rad), the
        physics before the switch (config/lander.yaml default 1)
    x10:
      lander: {secondary_strut.unloading_stiffness_factor: 10.0, buffer_rod.unloading_stiffness_factor: 10.0}
      reason: >-
        a tenth of the springback energy F^2/2k on both; the loading curves of Fig. 4 and 6 kept
    eq1:
      lander: {secondary_strut.unloading_stiffness_factor: 100.0, buffer_rod.unloading_stiffness_factor: 100.0}
      reason: >-
        Eq. 1 literally: the cushion's force "only capable when compression", "unidirectional
        plastic deformation" (no springback: 1 % of the elastic energy is left), and the
        pseudo-rigid-body rod (Section 3.3) taken as rigid-plastic likewise
# the thrusters-off arm of these is the landing of their first option (calibfit pairs with it)
on_arm_only: [b_push, eq3_reference]
post_readings:              # evaluated from each trajectory (no re-run): mars_lander_sim.core.criteria
  psi_plane: [terrain_fit, horizontal, footpads]
  h_min_window: [null, 1.0]           # null = whole run; 1.0 = the 1 s after first contact
  a_max_kind: [kinematic, accelerometer]
  nozzle_counts_as_failure: [true, false]
continuous:                 # Table 5 (missing): ranges of the space-filling design
  v_x.mean: [1.5, 2.6]      # m/s
  v_x.sigma: [0.1, 0.5]
  v_h.mean: [0.2, 1.2]      # m/s
  v_h.sigma: [0.1, 0.5]
  tilt.sigma: [0.5, 5.0]    # deg
  rate.sigma: [0.5, 5.0]    # deg/s
lhs_points: 14
lhs_seed: 14
