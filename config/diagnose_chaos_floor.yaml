# The chaotic floor of the diagnosis' model uncertainty (diagnose/chaosfloor.py): the part of the
# conditions' ensemble spread the single-axis pairs do not predict, added to the noise from the
# landing's predictability horizon on. scale and calibration are written by
# scripts/calibrate_chaosfloor.py fit --write (development seeds 286-290 of session 19; the grid's
# first non-zero scale: the true smallest scale lies in (0, 0.25]); frac, noise_units, hold_s and
# smooth_s are set by reasoning, not fitted (docs/assumptions.md, "Chaotic landings, session 19").
# enabled: false until the horizon is specific to chaos: on, the floor changes four verdict JSONs of the
# library generate(9, 1) (rec_003's, rec_005's, rec_006's mismatch sets, rec_008's located onset; the named
# verdicts and parameters stay), docs/diagnose.md "Chaotic landings, session 19". Off, the horizon and the
# floor's size are still in the verdict's `predictability`.
enabled: false
frac: 0.5
noise_units: 1.0
hold_s: 0.1
smooth_s: 0.02
scale: 0.25
calibration: "scripts/calibrate_chaosfloor.py fit /work/scratch/chaos19/st --margin 1.0: 9 clean recordings (8 on the slope, 8 with a horizon), 3 flagged without the floor; target no false alarm among those with a horizon: scale = 1.0 x their largest k_min = 0.25; leave-one-out 0 of 8; flagged at that scale 1 of 9 (1 without a horizon: beyond the floor)"
