"""grid.simulate_linear_starts: a refined candidate's projected start carries its simulated chi^2,
not the linear model's (session 16, fresh seed 44 rec_002: 20 359 linear against 35 031 simulated)."""
from __future__ import annotations

import numpy as np

from mars_lander_sim.diagnose.grid import simulate_linear_starts


def test_projected_starts_get_their_simulated_chi2_and_others_are_left() -> None:
    xs = {"slosh": np.array([120.0, 1.5]), "mass": np.array([-13.0]), "drift": np.array([1.0, 0.3])}
    best = {"slosh": (20359.0, xs["slosh"]), "mass": (25842.0, xs["mass"]), "drift": (30000.0, xs["drift"])}
    projected = [(("slosh", xs["slosh"].copy()), 20359.0), (("drift", xs["drift"].copy()), 30000.0)]
    calls: list[list[str]] = []

    def batch_z(rows: list[tuple[str, np.ndarray]]) -> list[np.ndarray]:
        calls.append([n for n, _x in rows])
        return [np.full(4, np.sqrt(35031.0 / 4)) for _ in rows]

    simulate_linear_starts(best, projected, {"slosh", "mass"}, batch_z)  # drift not refined: left
    assert calls == [["slosh"]]
    assert abs(best["slosh"][0] - 35031.0) < 1e-6 and best["slosh"][1] is xs["slosh"]
    assert best["mass"][0] == 25842.0 and best["drift"][0] == 30000.0
    simulate_linear_starts(best, [], {"slosh"}, batch_z)  # nothing projected: no simulation
    assert len(calls) == 1
