# The paper's terrain statistics (Dong et al. 2022, Section 4, Eq. 8-9), lunar data of its ref. 30.
# The campaign's preset (config/campaign.yaml): paper-lunar with the Eq. 10 extent read as r < D/2.
name: paper-lunar-bowl
description: "Lunar crater and rock laws of the paper (Eq. 8 and Eq. 9), craters as the bowl of Eq. 10 only (r < D/2)"
sources:
  - "Dong et al. 2022, Chinese Journal of Aeronautics 35(11), Section 4, Eq. 8-12, Algorithm 1"
craters:                    # Eq. 8: N_c = 10^-1 D^-2, D in [0.2, 40] m
  law:
    model: power_law
    pieces:
      - {log10_coef: -1.0, exponent: 2.0, d_lo: 0.2, d_hi: 40.0}
  d_min: 0.2                # Section 4: craters below 0.2 m are removed
  d_max: 40.0
rocks:                      # Eq. 9, two branches joined at 0.76 m
  law:
    model: power_law
    pieces:
      - {log10_coef: -2.52, exponent: 2.15, d_lo: 0.05, d_hi: 0.76}
      - {log10_coef: -2.62, exponent: 3.01, d_lo: 0.76, d_hi: 2.0}
  d_min: 0.05               # Section 4: rocks below 0.05 m are removed
  d_max: 2.0
size_x: 50.0                # l1, m (Section 6.2: 50 m x 50 m)
size_y: 50.0                # l2, m
sampler: algorithm1
crater_extent: 0.5         # Eq. 10 for r < D/2: the bowl only, no raised rim (docs/fidelity.md: 17 log-likelihood units over r < D)
