# the pad-normal scan's margin (padnormal.py), written by scripts/calibrate_padnormal.py
margin_q1: -5.93
calibration:
  rule: max(1.1 x largest clean score (0.9 x if negative), Gumbel quantile 1 - target)
  target_per_recording: 0.01
  corpora:
  - /work/scratch/pad18/c272
  - /work/scratch/pad18/c274
  n_clean: 10
  largest: -10.227942237615146
  gumbel_quantile: -5.932017823052464
  leave_one_out_false_alarms: 0
  command: python scripts/calibrate_padnormal.py fit --cal /work/scratch/pad18/c272
    /work/scratch/pad18/c274 --write
