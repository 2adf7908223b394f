# The chaotic floor of the diagnosis' model uncertainty (diagnose/chaosfloor.py): the part of the
# conditions' ensemble spread the single-axis pairs do not predict, added to the noise from the
# landing's predictability horizon on. Uncalibrated placeholder (scale 0: no floor) until
# scripts/calibrate_chaosfloor.py fit --write replaces scale and calibration.
scale: 0.0
frac: 0.5
noise_units: 1.0
hold_s: 0.1
smooth_s: 0.02
calibration: "uncalibrated"
