"""The detection stage alone on one recording of a generated corpus (shared by the outside tests)."""
from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml


def locate(corpus: Path, i: int) -> tuple[Any, dict[str, Any]]:
    """A Diagnoser that stopped after the located onset (``_locate_only``) on recording i, and its key."""
    from mars_lander_sim.diagnose.fitting import Diagnoser

    key = yaml.safe_load((corpus / "key.yaml").read_text())["recordings"][i]
    d = Diagnoser()
    d._locate_only = True
    d.fit(corpus / key["bag"])
    return d, key
