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
      reason: whole-lander CoM 0.879 m above the footpad soles, standing (today)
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
        lander's CoM stands about 1.38 m above the soles and the gear is unchanged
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
