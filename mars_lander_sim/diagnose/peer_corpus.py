"""Diagnosis recordings from an independent simulator: the MuJoCo peer lander (issue 16).

The concealed-effect corpus (corpus.py) makes its 'real' recordings with our own simulator plus
an injected term, so every mismatch is one the library could in principle write. Here the
'real' touchdown comes from `mars_lander_sim.peer.mujoco_lander` (docs/peer_mujoco.md): its own
contact model (MuJoCo soft contact, Coulomb friction, no trapped-pad damping), its own crush and
rod models (rigid-plastic dry friction with hardening), its own masses of the moving gear parts,
its own integrator. The mismatch the diagnosis sees is therefore a genuine model-form difference.

The recording is made exactly as the corpus makes its recordings: the drop-rig environment
(Earth gravity, no engine: corpus.ENVIRONMENT), the profile's channels sampled at their own rate
and phase with the profile's white noise and per-recording bias (corpus._sensor_view), a
recording clock offset, and a log sheet (planned conditions) that differs from the truth by the
rig's dispersion. The answer "key" of such a recording is only its true conditions: there is
no named term to find.
"""
from __future__ import annotations

from typing import Any

import numpy as np

from mars_lander_sim.core.conditions import LandingConditions
from mars_lander_sim.diagnose.corpus import ENVIRONMENT, SIM_SPAN, _sensor_view, planned_from, setup_dict
from mars_lander_sim.diagnose.profiles import DROP_RIG, RecordingProfile
from mars_lander_sim.diagnose.recording import Recording
from mars_lander_sim.diagnose.simchannels import SimRun, make_context, raw_channels, rig_config
from mars_lander_sim.common.errors import DiagnoseError

#: MuJoCo step and output step of the peer truth, s (finer than the 1 ms benchmark step, like
#: the corpus' truth, so the sensor resampling does not smooth the impact)
DT_PEER = 2.5e-4


def peer_recording(cfg: Any, conditions: LandingConditions, profile: RecordingProfile = DROP_RIG,
                   seed: int = 0, settings: Any = None) -> Recording:
    """A drop-rig (or flight-profile) recording of the MuJoCo peer landing with ``conditions``.

    cfg: the LanderConfig the peer is built from (its rig variant is made here: Earth gravity,
    no engine, DT_PEER steps, SIM_SPAN s simulated); seed: noise, bias, sample phase, clock
    offset and log-sheet dispersion; settings: PeerSettings (default: the peer's, at DT_PEER).
    Raises DiagnoseError if the peer lander never touches down; PeerError if mujoco is absent.
    """
    from mars_lander_sim.peer.mujoco_lander import MujocoLander, PeerSettings

    rng = np.random.default_rng(np.random.SeedSequence(seed))
    rcfg = rig_config(cfg, {"environment": ENVIRONMENT}, DT_PEER, DT_PEER, SIM_SPAN)
    st = settings if settings is not None else PeerSettings(dt=DT_PEER, chunk_steps=int(round(0.01 / DT_PEER)))
    run = MujocoLander(rcfg, st).simulate([conditions], thrusters_on=False, t_end=SIM_SPAN)
    traj = run.traj
    fn = np.linalg.norm(np.asarray(traj.pad_force), axis=-1).max(axis=-1)  # (1, T)
    touched = fn > 0.0
    if not touched.any():
        raise DiagnoseError("the peer lander never touched the ground; check the conditions")
    t_touch = np.asarray(traj.t)[np.argmax(touched, axis=1)]
    plane = (float(np.deg2rad(conditions.alpha_s_deg)), float(np.deg2rad(conditions.beta_s_deg)))
    sim = SimRun(traj=traj, terms=[], ctx=make_context(rcfg, plane, 1), t_touch=t_touch)
    truth = raw_channels(sim, 0, profile, profile.pre_s + 0.02)
    clock = float(rng.uniform(100.0, 1000.0))
    true = {k: float(getattr(conditions, k)) for k in conditions.__dataclass_fields__}
    setup = setup_dict(cfg, planned_from(true, rng), profile)
    rec = Recording(profile=profile, setup=setup,
                    channels=_sensor_view(truth, profile, float(t_touch[0]), rng, clock),
                    source=f"mujoco peer (seed {seed})")
    return rec
