#!/usr/bin/env bash
# Static checks after the import contract: ruff (lint) and mypy (types). Run by `make check`.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
ruff check mars_lander_sim mars_lander_gnc mars_lander_terrain test scripts launch
mypy
