"""core/model/__init__: numba's cache is keyed by the model's sources (an edit of forces.py
alone must not run the old, inlined forces from the cache of kernel.advance)."""
from __future__ import annotations

import shutil
from pathlib import Path

import numba

import mars_lander_sim.core.model as model
from mars_lander_sim.core.model import kernel


def test_cache_dir_is_the_one_of_the_current_sources() -> None:
    assert numba.config.CACHE_DIR == model.model_cache_dir()
    assert kernel.advance._cache._cache_path.startswith(model.model_cache_dir())


def test_an_edit_of_any_model_source_changes_the_cache_dir(tmp_path: Path, monkeypatch) -> None:
    pkg = tmp_path / "model"
    shutil.copytree(Path(model.__file__).parent, pkg, ignore=shutil.ignore_patterns("__pycache__"))
    monkeypatch.setattr(model, "__file__", str(pkg / "__init__.py"))
    before = model.model_cache_dir()
    (pkg / "forces.py").write_text((pkg / "forces.py").read_text() + "\n# an edit\n")
    assert model.model_cache_dir() != before
