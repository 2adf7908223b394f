# The sensor-local glitch scan's clean floor (sensorscan.py), written by
# scripts/calibrate_sensorscan.py fit --cal /work/scratch/sens17/cal268 /work/scratch/sens17/cal269 /work/scratch/sens17/cal270 --margin 1.1: per class and bin the larger of 1.1 x the largest clean max |Z| of 24 clean recordings and their Gumbel 1 - 0.01 / 20 quantile; leave-one-out 1 of 24
profile: drop_rig
bins_s:
- 0.0
- 0.05
- 0.1
- 0.2
- 0.4
- 10.0
lengths_s:
- 0.002
- 0.005
- 0.01
- 0.015
- 0.02
- 0.03
- 0.04
- 0.05
- 0.06
- 0.08
- 0.1
threshold:
  accel:
  - 6.39596627802241
  - 7.895739148248181
  - 10.62272257652161
  - 13.871352866737109
  - 22.227919931958557
  pose_pos:
  - 8.382901326241033
  - 6.8469731908900595
  - 7.194042033212469
  - 6.748324562688513
  - 7.781870884758069
  pose_att:
  - 6.747235284802429
  - 6.688274785968655
  - 6.608247168702537
  - 6.617448656704844
  - 6.047147285950192
  stroke:
  - 10.824057467795795
  - 7.514180301962497
  - 8.310629361673548
  - 8.732562008052396
  - 9.681257763720907
target_rate: 0.01
calibration: 'scripts/calibrate_sensorscan.py fit --cal /work/scratch/sens17/cal268
  /work/scratch/sens17/cal269 /work/scratch/sens17/cal270 --margin 1.1: per class
  and bin the larger of 1.1 x the largest clean max |Z| of 24 clean recordings and
  their Gumbel 1 - 0.01 / 20 quantile; leave-one-out 1 of 24'
