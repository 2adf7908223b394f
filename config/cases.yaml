# Named landing cases. conditions: Section 3.1 fields (deg, m/s, deg/s);
# overrides: dotted lander-config keys; thrusters: attitude thrusters on or off.
cases:
  table4-1:
    description: "Drop test case 1 (Table 4): plane, no slope, slow; Earth drop rig, no engine, no thrusters"
    conditions: {alpha_s_deg: 0.0, beta_s_deg: 0.0, v_h: 0.99, beta_v_deg: 180.0, v_x: 2.86,
                 theta_y_deg: -0.09, theta_x_deg: 45.12, theta_z_deg: 0.16}
    overrides: {planet.gravity: 9.81, main_engine.thrust_to_weight: 0.0}
    thrusters: false
    paper: {mean_stroke_error_mm: 2.80, mean_relative_stroke_error: 0.105, mean_H_M_error_mm: 2.17, H_M_relative_error: 0.0025}
  table4-2:
    description: "Drop test case 2 (Table 4): 8 deg slope, faster; Earth drop rig, no engine, no thrusters"
    conditions: {alpha_s_deg: 8.0, beta_s_deg: 0.0, v_h: 1.29, beta_v_deg: 0.0, v_x: 3.01,
                 theta_y_deg: 0.55, theta_x_deg: 45.12, theta_z_deg: 0.26}
    overrides: {planet.gravity: 9.81, main_engine.thrust_to_weight: 0.0}
    thrusters: false
  nominal:
    description: "Mars touchdown, level ground, nominal velocities"
    conditions: {v_h: 0.5, beta_v_deg: 0.0, v_x: 2.0}
    thrusters: true
  hard-tip:
    description: "Hard downhill touchdown on a 16 deg slope: crushes struts hard; with the CoM at the body datum it overturns without thrusters and stands with them (the thrusters' effect; v_h 2.0 m/s before the B thrusters became a couple, docs/fidelity.md)"
    conditions: {alpha_s_deg: 16.0, beta_s_deg: 45.0, v_h: 1.6, beta_v_deg: 45.0, v_x: 4.0,
                 theta_y_deg: -6.0, theta_z_deg: 6.0}
    thrusters: false
  near-tip:
    description: "Downhill touchdown on a 20 deg slope near the overturning boundary (thruster effect; v_h 1.75 m/s before the CoM moved to the body datum, 1.0 before the B thrusters became a couple, docs/fidelity.md)"
    conditions: {alpha_s_deg: 20.0, beta_s_deg: 0.0, v_h: 0.6, beta_v_deg: 0.0, v_x: 2.5}
    thrusters: true
  tip-over:
    description: "Downhill touchdown on a 20 deg slope that overturns without thrusters"
    conditions: {alpha_s_deg: 20.0, beta_s_deg: 0.0, v_h: 2.0, beta_v_deg: 0.0, v_x: 2.5}
    thrusters: false
  slow:
    description: "Slow vertical touchdown on level ground: crushes nothing"
    conditions: {v_x: 0.3}
    thrusters: true
