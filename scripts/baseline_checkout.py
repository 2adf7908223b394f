#!/usr/bin/env python3
"""A baseline checkout for scripts/bench_diagnose.py --baseline, with this checkout's warm numba cache.

    python scripts/baseline_checkout.py REV DIR [--cache NUMBA_CACHE_DIR]

Writes ``git archive REV`` into DIR (a new or empty directory), then lets DIR's processes load the
compiled kernel of this checkout instead of compiling it again (4-14 CPU min on this machine): numba
keys a source directory's cache by the sha1 of its absolute path and checks each source file's
(mtime, size), so for every source file of DIR whose bytes equal this checkout's, the mtime is set to
this checkout's, and each cached source directory (under every ``model-*`` directory of the cache,
core/model/__init__.py's key of the model's sources) is copied to DIR's name for it. A file that
differs (the change under test) keeps its own mtime: numba compiles it afresh on first use, once.
The cache is NUMBA_CACHE_DIR (or ``--cache``): run both checkouts with the same one.
Prints the copied cache directories. Nothing of this checkout is changed.
"""
from __future__ import annotations

import argparse
import filecmp
import hashlib
import os
import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
#: The packages whose sources hold numba functions (cache=True), relative to a checkout.
PACKAGES = ("mars_lander_sim/core/model", "mars_lander_sim/core", "mars_lander_terrain", "mars_lander_sim/diagnose",
            "mars_lander_sim/campaign", "mars_lander_gnc")


def cache_name(src_dir: Path) -> str:
    """numba's cache sub-directory name of a source directory (caching._CacheLocator.get_suitable_cache_subpath)."""
    path = os.path.abspath(src_dir)
    return f"{os.path.split(path)[-1]}_{hashlib.sha1(path.encode()).hexdigest()}"


def share_cache(dst: Path, cache: Path) -> list[str]:
    """Give checkout ``dst`` this checkout's cache entries of its identical sources (module doc)."""
    copied = []
    for rel in PACKAGES:
        mine, theirs = ROOT / rel, dst / rel
        if not theirs.is_dir():
            continue
        for f in theirs.glob("*.py"):
            g = mine / f.name
            if g.is_file() and filecmp.cmp(f, g, shallow=False):
                st = g.stat()
                os.utime(f, ns=(st.st_atime_ns, st.st_mtime_ns))
        for model in cache.glob("model-*"):
            src = model / cache_name(mine)
            if src.is_dir():
                out = model / cache_name(theirs)
                shutil.rmtree(out, ignore_errors=True)
                shutil.copytree(src, out)
                copied.append(str(out))
    return copied


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("rev", help="the git revision to check out (e.g. main)")
    ap.add_argument("dir", type=Path, help="a new or empty directory")
    ap.add_argument("--cache", type=Path, default=None, help="the numba cache base (default: NUMBA_CACHE_DIR)")
    args = ap.parse_args()
    cache = args.cache or (Path(os.environ["NUMBA_CACHE_DIR"]) if os.environ.get("NUMBA_CACHE_DIR") else None)
    if cache is None or not cache.is_dir():
        raise SystemExit("baseline_checkout: no numba cache: set NUMBA_CACHE_DIR (or --cache) to this checkout's")
    if args.dir.exists() and any(args.dir.iterdir()):
        raise SystemExit(f"baseline_checkout: {args.dir} is not empty")
    args.dir.mkdir(parents=True, exist_ok=True)
    tar = subprocess.run(["git", "-C", str(ROOT), "archive", args.rev], capture_output=True, check=False)
    if tar.returncode != 0:
        raise SystemExit(f"baseline_checkout: git archive {args.rev}: {tar.stderr.decode().strip()}")
    subprocess.run(["tar", "-x", "-C", str(args.dir)], input=tar.stdout, check=True)
    for line in share_cache(args.dir.resolve(), cache):
        print(line)
    return 0


if __name__ == "__main__":
    sys.exit(main())
