# Monte Carlo stability campaign (Dong et al. 2022, Section 6.2-6.3, Fig. 13).
# Loaded into mars_lander_sim.campaign.config.CampaignConfig (frozen, extra fields refused).
# Only seed, site_margin_m, t_end_s, terrain and the dispersions change sample k's numbers
# (they are hashed into DIR/manifest.json); samples, batch_size, workers and the report
# settings may change between a run and its resume.
seed: 2022                 # one seed; sample k draws from SeedSequence(seed, spawn_key=(k,))
samples: 1500              # per arm (Section 6.2: 1500 simulation samples)
paired: true               # Section 6.3: the same samples again with the thrusters off
batch_size: 50             # samples stepped together as arrays per task (results do not depend on it)
workers: 2                 # local worker processes, spawn start method (1 = in-process)
site_margin_m: 2.0         # m, sites at least a lander radius (~1.6 m to the footpad rims) from the edges
t_end_s: 10.0              # s per landing (Section 3.6: 10 s)
lander_config: null        # null = config/lander.yaml (relative paths: to this file)
extensions: null           # null = none; a model_extensions.yaml (e.g. from mars-lander diagnose --out)
dispersions_file: dispersions.yaml   # relative to this file
terrain:
  length_m: 50.0           # Section 6.2: 50 m x 50 m
  width_m: 50.0
  seed: null               # null = the campaign seed
  preset: paper-lunar-bowl # the paper's lunar crater and rock statistics (Eq. 8-9), Eq. 10 read as r < D/2 (docs/fidelity.md), config/terrain_paper-lunar-bowl.yaml
  sampler: algorithm1      # Algorithm 1 as written ('exact' = Poisson / inverse-transform sampler)
  alpha_s_deg: 0.0         # datum-plane slope (Fig. 10 shows a level field)
  beta_s_deg: 0.0
grid_cell_m: 5.0           # m, regional stability cells (Fig. 15b)
worst_samples: 8           # rows of the report's worst-samples table
bootstrap: 2000            # bootstrap resamples for the median intervals
