"""common/frames.py: the body-control rotation as scipy forms it, and no scipy at import."""
from __future__ import annotations

import subprocess
import sys

import numpy as np
from scipy.spatial.transform import Rotation

from mars_lander_sim.common import frames


def test_body_from_control_is_scipys_matrix_bit_for_bit() -> None:
    expected = Rotation.from_euler("z", frames.CONTROL_FRAME_ANGLE).as_matrix()
    assert np.array_equal(frames.R_BODY_FROM_CONTROL, expected)


def test_importing_frames_does_not_import_scipy() -> None:
    code = ("import sys, mars_lander_sim.common.frames as f; "
            "assert 'scipy' not in sys.modules, 'scipy imported'; "
            "f.quat_from_R(f.R_BODY_FROM_CONTROL); assert 'scipy.spatial' in sys.modules")
    subprocess.run([sys.executable, "-c", code], check=True, timeout=60)
