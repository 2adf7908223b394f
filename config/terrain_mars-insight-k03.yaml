# Mars preset: Golombek rock model and Hartmann & Daubar (2016) craters at a 1 Ga model age,
# capped by the Hartmann (1984) saturation equilibrium. Derivations in docs/terrain.md.
name: mars-insight-k03
description: "Mars: Golombek rocks, InSight-like rock abundance (k = 0.03); Hartmann-Daubar craters, 1 Ga, saturated"
sources:
  - "Golombek & Rapp 1997, JGR 102(E2) 4117; Golombek et al. 2003, JGR 108(E12) 8086: F_k(D) = k exp(-q D), q = 1.79 + 0.152/k"
  - "Hartmann & Daubar 2016, Meteoritics & Planetary Science: decameter crater production (1 Ga isochron, root-2 bins)"
  - "Hartmann 2005, Icarus 174; Michael 2013, Icarus 226: chronology N(1 km) = 3.79e-14 (exp(6.93 T) - 1) + 5.84e-4 T"
  - "Hartmann 1984, Icarus 60: saturation equilibrium log N = -1.14 - 1.83 log D (cumulative, km)"
craters:
  law:
    model: hartmann_daubar_2016
    age_ga: 1.0
    saturation: true
  d_min: 0.2
  d_max: 40.0
rocks:
  law:
    model: golombek
    k: 0.03
  d_min: 0.05
  d_max: 3.0                # Golombek model fitted to rocks up to a few metres
size_x: 50.0
size_y: 50.0
sampler: algorithm1
