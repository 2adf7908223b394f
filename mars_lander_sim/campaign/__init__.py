"""Monte Carlo stability campaign (Section 6 of Dong et al. 2022): config, seeding, runner,
results table, statistics, report and calibration. Entry point: `mars-lander campaign`;
guide: docs/campaign.md."""
from __future__ import annotations
