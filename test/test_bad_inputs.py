"""Bad-input corpus (issue 11, "What to show"): every bad input gets one line and its exit code.

Table-driven: each `Case` names the argv of `mars-lander`, the files to create in an empty
working directory, the expected exit code and a regex the single stderr line must match.
For every case: the exit code, exactly one non-empty line on stderr, no "Traceback", and no
existing file changed and no new file left behind (sha256 of every file under the working
directory before and after).

How they run: one subprocess of the venv's interpreter imports the installed entry point
(`mars_lander_sim.cli.main:main`, what the `mars-lander` script calls) once, then forks a
fresh child per case (its own cwd, stdout and stderr files, exit code; an uncaught exception
prints its traceback and exits 1, as the script would). That keeps ~90 cases near 30 s on a
loaded 2-core machine, where a cold `mars-lander` costs ~0.7 s CPU of imports each. A sample
of cases (`SPOT_CHECK`) also runs through the real `mars-lander` executable, and must give the
very same code and stderr.
Cases in other owners' areas that fail today are marked xfail(strict=True) with the owner.
"""
from __future__ import annotations

import hashlib
import json
import os
import re
import shutil
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np
import pytest
import yaml

REPO = Path(__file__).resolve().parents[1]
CONFIG = REPO / "config"
EXE = shutil.which("mars-lander") or str(Path(sys.executable).with_name("mars-lander"))
BINARY = b"\x89PNG\r\n\x1a\n\x00\xff\xfe" + bytes(range(256)) * 4
LAND = ("land", "--case", "table4-1", "--t-end", "0.01")
FileSpec = Any  # bytes | str | Callable[[Path], None]


@dataclass
class Case:
    id: str
    argv: tuple[str, ...]
    regex: str
    files: dict[str, FileSpec] = field(default_factory=dict)
    code: int = 2
    owner: str | None = None  # set: fails today in another owner's area (xfail strict)
    new_files_ok: bool = False


def _yaml(path: Path, edit: Callable[[dict], None]) -> str:
    data = yaml.safe_load(path.read_text())
    edit(data)
    return yaml.safe_dump(data, sort_keys=False)


def lander(edit: Callable[[dict], None]) -> str:
    return _yaml(CONFIG / "lander.yaml", edit)


def preset(edit: Callable[[dict], None]) -> str:
    return _yaml(CONFIG / "terrain_paper-lunar.yaml", edit)


def campaign(edit: Callable[[dict], None]) -> str:
    def full(d: dict) -> None:
        d["dispersions_file"] = str(CONFIG / "dispersions.yaml")
        edit(d)
    return _yaml(CONFIG / "campaign.yaml", full)


def dispersions(edit: Callable[[dict], None]) -> str:
    return _yaml(CONFIG / "dispersions.yaml", edit)


def setv(*path_value: Any) -> Callable[[dict], None]:
    *path, value = path_value

    def edit(d: dict) -> None:
        for p in path[:-1]:
            d = d[p]
        d[path[-1]] = value
    return edit


def delete(*path: str) -> Callable[[dict], None]:
    def edit(d: dict) -> None:
        for p in path[:-1]:
            d = d[p]
        del d[path[-1]]
    return edit


# --- bags and terrain files, built once per module ------------------------------------------
def _good_bag(dst: Path) -> None:
    from mars_lander_sim.ros import bagio

    shutil.copytree(REPO / "bags" / "nominal", dst)
    bagio.add_crcs(next(dst.glob("*.mcap")))


def _mcap(d: Path) -> Path:
    return next(d.glob("*.mcap"))


def bag_flipped(n: int) -> Callable[[Path], None]:
    def make(dst: Path) -> None:
        _good_bag(dst)
        f = _mcap(dst)
        data = bytearray(f.read_bytes())
        rng = np.random.default_rng(n)
        for i in rng.choice(np.arange(len(data) // 100, len(data) * 9 // 10), n, replace=False):
            data[i] ^= 0xFF
        f.write_bytes(bytes(data))
    return make


def bag_truncated(dst: Path) -> None:
    _good_bag(dst)
    f = _mcap(dst)
    f.write_bytes(f.read_bytes()[: f.stat().st_size // 2])


def bag_without_metadata(dst: Path) -> None:
    _good_bag(dst)
    (dst / "metadata.yaml").unlink()


def bag_old_schema(dst: Path) -> None:
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore, get_types_from_msg

    from mars_lander_sim.ros import bagio

    store = get_typestore(Stores.ROS2_JAZZY)
    types: dict = {}
    for p in sorted((bagio.msg_defs_dir() / "msg").glob("*.msg")):
        text = p.read_text()
        if p.stem == "LanderState":
            text = re.sub(r"^float64\[4\] buffer_rod_shift\s*$", "", text, flags=re.M)
        types.update(get_types_from_msg(text, f"mars_lander_msgs/msg/{p.stem}"))
    store.register(types)
    with bagio.BagReader(REPO / "bags" / "nominal") as r:
        msgs = list(r.messages())
        custom = r.custom_data
    with Writer(dst, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        for k, v in custom.items():
            w.set_custom_data(k, v)
        conns: dict = {}
        for topic, t, m in msgs:
            mt = type(m).__msgtype__
            if topic not in conns:
                conns[topic] = w.add_connection(topic, mt, typestore=store)
            cls = store.types[mt]
            m = cls(**{f: getattr(m, f) for f in cls.__dataclass_fields__})
            w.write(conns[topic], t, store.serialize_cdr(m, mt))


def bag_only_unknown_topic(dst: Path) -> None:
    from mars_lander_sim.ros import bagio, graphmsgs

    with bagio.BagWriter(dst) as w:
        for k in range(3):
            w.write("/clock", k * 10_000_000, graphmsgs.clock_msg(k * 10_000_000))


def bag_not_mcap(dst: Path) -> None:
    _good_bag(dst)
    _mcap(dst).write_bytes(BINARY)


def terrain_file(dst: Path) -> None:
    from mars_lander_terrain.generate import generate_terrain
    from mars_lander_terrain.io import save_terrain

    save_terrain(generate_terrain("mars-k05", seed=1, size=(12.0, 12.0)), dst)


def terrain_version2(dst: Path) -> None:
    terrain_file(dst)
    with np.load(dst) as d:
        arrays = {k: d[k] for k in d.files}
    arrays["format_version"] = np.array(2)
    with dst.open("wb") as fh:
        np.savez(fh, **arrays)


def terrain_truncated(dst: Path) -> None:
    terrain_file(dst)
    dst.write_bytes(dst.read_bytes()[: dst.stat().st_size // 2])


def npz_foreign(dst: Path) -> None:
    with dst.open("wb") as fh:
        np.savez(fh, a=np.arange(3))


def csv_text(text: str) -> str:
    return text


def _first_csv_column() -> str:
    from mars_lander_sim.diagnose.csv_import import csv_columns
    from mars_lander_sim.diagnose.profiles import get_profile

    return next(iter(csv_columns(get_profile("drop_rig")).values()))[0]


CSV_COL = _first_csv_column()
SETUP = yaml.safe_dump({"lander": "", "terrain": {"alpha_s_deg": 0.0, "beta_s_deg": 0.0}})

CASES: list[Case] = [
    # --- lander config (land --config) ---
    Case("lander-missing", (*LAND, "--config", "none.yaml"), r"cannot read lander config none\.yaml: file not found"),
    Case("lander-binary", (*LAND, "--config", "l.yaml"), r"l\.yaml: not a text file \(byte 0x89", {"l.yaml": BINARY}),
    Case("lander-malformed", (*LAND, "--config", "l.yaml"), r"l\.yaml: not valid YAML", {"l.yaml": "a: [1, 2\n"}),
    Case("lander-list", (*LAND, "--config", "l.yaml"), r"expected a mapping .* got list", {"l.yaml": "- 1\n"}),
    Case("lander-empty", (*LAND, "--config", "l.yaml"), r"expected a mapping .* got NoneType", {"l.yaml": ""}),
    Case("lander-dir", (*LAND, "--config", "d"), r"cannot read lander config d: it is a directory", {"d/x": "1"}),
    Case("lander-unknown-field", (*LAND, "--config", "l.yaml"), r"field 'planet\.colour': Extra inputs",
         {"l.yaml": lander(setv("planet", "colour", "red"))}),
    Case("lander-gravity-bool", (*LAND, "--config", "l.yaml"),
         r"field 'planet\.gravity': a number is needed, got the boolean True", {"l.yaml": lander(setv("planet", "gravity", True))}),
    Case("lander-gravity-nan", (*LAND, "--config", "l.yaml"), r"field 'planet\.gravity': must be a finite number",
         {"l.yaml": lander(setv("planet", "gravity", float("nan")))}),
    Case("lander-criteria-inf", (*LAND, "--config", "l.yaml"), r"field 'criteria\.h_min': must be a finite number",
         {"l.yaml": lander(setv("criteria", "h_min", float("inf")))}),
    Case("lander-gravity-text", (*LAND, "--config", "l.yaml"), r"field 'planet\.gravity'",
         {"l.yaml": lander(setv("planet", "gravity", "strong"))}),
    Case("lander-mass-negative", (*LAND, "--config", "l.yaml"), r"field 'mass\.main_body': Input should be greater than 0",
         {"l.yaml": lander(setv("mass", "main_body", -5.0))}),
    Case("lander-inertia-short", (*LAND, "--config", "l.yaml"), r"field 'mass\.inertia_diag",
         {"l.yaml": lander(setv("mass", "inertia_diag", [1.0, 2.0]))}),
    Case("lander-rings-bool", (*LAND, "--config", "l.yaml"), r"field 'contact\.disc_rings': a number is needed",
         {"l.yaml": lander(setv("contact", "disc_rings", False))}),
    Case("lander-missing-section", (*LAND, "--config", "l.yaml"), r"field 'sim': Field required",
         {"l.yaml": lander(delete("sim"))}),
    Case("lander-version", (*LAND, "--config", "l.yaml"), r"field 'format_version'",
         {"l.yaml": lander(setv("format_version", 2))}),
    # --- terrain presets (terrain generate --preset) ---
    Case("preset-missing", ("terrain", "generate", "--preset", "p.yaml", "--out", "o.npz"),
         r"cannot read terrain preset p\.yaml: file not found"),
    Case("preset-unknown-name", ("terrain", "generate", "--preset", "venus", "--out", "o.npz"),
         r"unknown terrain preset 'venus' \(choose one of"),
    Case("preset-binary", ("terrain", "generate", "--preset", "p.yaml", "--out", "o.npz"), r"p\.yaml: not a text file",
         {"p.yaml": BINARY}),
    Case("preset-size-bool", ("terrain", "generate", "--preset", "p.yaml", "--out", "o.npz"),
         r"field 'size_x': a number is needed, got the boolean True", {"p.yaml": preset(setv("size_x", True))}),
    Case("preset-unknown-field", ("terrain", "generate", "--preset", "p.yaml", "--out", "o.npz"),
         r"field 'colour': Extra inputs", {"p.yaml": preset(setv("colour", 1))}),
    Case("preset-dmax-below-dmin", ("terrain", "generate", "--preset", "p.yaml", "--out", "o.npz"),
         r"field 'rocks\.d_max' must exceed d_min", {"p.yaml": preset(setv("rocks", "d_max", 0.01))}),
    Case("preset-nan-dmin", ("terrain", "generate", "--preset", "p.yaml", "--out", "o.npz"),
         r"field 'craters\.d_min': must be a finite number", {"p.yaml": preset(setv("craters", "d_min", float("nan")))}),
    Case("preset-law-unknown", ("terrain", "generate", "--preset", "p.yaml", "--out", "o.npz"),
         r"field 'craters\.law", {"p.yaml": preset(setv("craters", "law", {"model": "fractal"}))}),
    Case("preset-max-features-zero", ("terrain", "generate", "--preset", "p.yaml", "--out", "o.npz"),
         r"field 'max_features': Input should be greater than 0", {"p.yaml": preset(setv("max_features", 0))}),
    Case("preset-dense-rocks", ("terrain", "generate", "--preset", "p.yaml", "--out", "o.npz"),
         r"would hold about .* rocks, over the limit of 1,000,000 features",
         {"p.yaml": preset(lambda d: d["rocks"]["law"]["pieces"][0].__setitem__("log10_coef", 3.0))}),
    # --- campaign and dispersions YAML (campaign --config) ---
    Case("campaign-missing", ("campaign", "--config", "c.yaml", "--out", "run", "--samples", "2", "--workers", "1"),
         r"c\.yaml"),
    Case("campaign-binary", ("campaign", "--config", "c.yaml", "--out", "run", "--samples", "2", "--workers", "1"),
         r"c\.yaml: not a text file", {"c.yaml": BINARY}),
    Case("campaign-malformed", ("campaign", "--config", "c.yaml", "--out", "run", "--samples", "2", "--workers", "1"),
         r"c\.yaml: not valid YAML", {"c.yaml": "seed: [\n"}),
    Case("campaign-seed-bool", ("campaign", "--config", "c.yaml", "--out", "run", "--samples", "2", "--workers", "1"),
         r"field 'seed': a number is needed, got the boolean True", {"c.yaml": campaign(setv("seed", True))}),
    Case("campaign-unknown-field", ("campaign", "--config", "c.yaml", "--out", "run", "--samples", "2", "--workers", "1"),
         r"field 'sampels'", {"c.yaml": campaign(setv("sampels", 3))}),
    Case("campaign-margin-nan", ("campaign", "--config", "c.yaml", "--out", "run", "--samples", "2", "--workers", "1"),
         r"field 'site_margin_m': must be a finite number", {"c.yaml": campaign(setv("site_margin_m", float("nan")))}),
    Case("dispersions-bool", ("campaign", "--config", "c.yaml", "--out", "run", "--samples", "2", "--workers", "1"),
         r"d\.yaml: field 'v_h\.mean': a number is needed",
         {"d.yaml": dispersions(setv("v_h", "mean", True)), "c.yaml": campaign(setv("dispersions_file", "d.yaml"))}),
    Case("dispersions-missing-law", ("campaign", "--config", "c.yaml", "--out", "run", "--samples", "2", "--workers", "1"),
         r"d\.yaml: field 'v_x': Field required",
         {"d.yaml": dispersions(delete("v_x")), "c.yaml": campaign(setv("dispersions_file", "d.yaml"))}),
    # --- command-line values ---
    Case("case-unknown", ("land", "--case", "nope", "--t-end", "0.01"), r"unknown case 'nope'; known:"),
    Case("t-end-negative", ("land", "--case", "table4-1", "--t-end", "-1"), r"--t-end must be > 0 s"),
    Case("t-end-nan", ("land", "--case", "table4-1", "--t-end", "nan"), r"--t-end"),
    Case("t-end-huge", ("land", "--case", "table4-1", "--t-end", "1e9"), r"t_end must be in \(0, 600\] s, got 1e\+09"),
    Case("v-x-nan", (*LAND, "--v-x", "nan"), r"v_x is not finite"),
    Case("v-x-huge", (*LAND, "--v-x", "1000"), r"v_x=1000\.0 m/s .* outside \+-50"),
    Case("v-x-text", (*LAND, "--v-x", "fast"), r"invalid float value: 'fast'"),
    Case("seed-text", ("terrain", "generate", "--seed", "one", "--out", "o.npz"), r"invalid int value: 'one'"),
    Case("set-gravity-bool", (*LAND, "--set", "planet.gravity=true"), r"field 'planet\.gravity': a number is needed"),
    Case("set-unknown", (*LAND, "--set", "planet.colour=1"), r"unknown config field 'planet\.colour'"),
    Case("set-no-equals", (*LAND, "--set", "planet.gravity"), r"--set expects KEY=VALUE"),
    Case("site-nan", (*LAND, "--site", "nan", "0"), r"landing site \(nan, 0\.0\) is not two finite numbers"),
    Case("terrain-missing", (*LAND, "--terrain", "t.npz"), r"t\.npz: file not found"),
    Case("terrain-site-off-field", (*LAND, "--terrain", "t.npz", "--site", "0", "0"),
         r"landing site \(0, 0\) m puts the footpads .* off the terrain field", {"t.npz": terrain_file}),
    Case("plot-bad-suffix", (*LAND, "--plot", "x.txt"), r"--plot"),
    Case("plot-dir-missing", (*LAND, "--plot", "no/such/dir/x.png"), r"--plot"),
    Case("extensions-missing", (*LAND, "--extensions", "e.yaml"), r"e\.yaml"),
    Case("campaign-dir-missing", ("land", "--campaign", "nodir", "--sample", "0"), r"nodir"),
    Case("gen-out-exists", ("terrain", "generate", "--out", "o.npz"), r"--out o\.npz exists already; not overwriting",
         {"o.npz": b"precious"}),
    Case("gen-seed-negative", ("terrain", "generate", "--seed", "-1", "--out", "o.npz"), r"seed must be a non-negative"),
    Case("gen-huge-field", ("terrain", "generate", "--size", "1e7", "1e7", "--out", "o.npz"),
         r"would hold about .* over the limit of 1,000,000 features"),
    Case("gen-zero-size", ("terrain", "generate", "--size", "0", "10", "--out", "o.npz"), r"terrain size must be positive"),
    Case("gen-slope-95", ("terrain", "generate", "--slope-deg", "95", "--out", "o.npz"), r"--slope-deg must be in \[0, 90\)"),
    Case("gen-png-suffix", ("terrain", "generate", "--out", "o.npz", "--png", "o.jpg"), r"--png o\.jpg: .* must end in \.png"),
    Case("gen-max-features-zero", ("terrain", "generate", "--out", "o.npz", "--max-features", "0"),
         r"max_features must be a positive integer"),
    Case("terrain-no-action", ("terrain",), r"choose an action: generate, info"),
    Case("bag-no-action", ("bag",), r"choose an action: info"),
    # --- terrain files (terrain info) ---
    Case("tinfo-missing", ("terrain", "info", "t.npz"), r"t\.npz: file not found"),
    Case("tinfo-binary", ("terrain", "info", "t.npz"), r"t\.npz: not a terrain file \(not an \.npz archive\)",
         {"t.npz": BINARY}),
    Case("tinfo-text", ("terrain", "info", "t.npz"), r"t\.npz: not a terrain file \(not an \.npz archive\)",
         {"t.npz": "hello\n"}),
    Case("tinfo-truncated", ("terrain", "info", "t.npz"), r"t\.npz: not a readable terrain file", {"t.npz": terrain_truncated}),
    Case("tinfo-foreign-npz", ("terrain", "info", "t.npz"), r"t\.npz: not a readable terrain file", {"t.npz": npz_foreign}),
    Case("tinfo-version-2", ("terrain", "info", "t.npz"), r"format version 2 not supported", {"t.npz": terrain_version2}),
    # --- bags (evaluate, bag info) ---
    Case("bag-missing", ("evaluate", "b"), r"bag not found: b"),
    Case("bag-plain-file", ("evaluate", "b.txt"), r"not a rosbag2 bag: b\.txt", {"b.txt": "x"}),
    Case("bag-no-metadata", ("evaluate", "b"), r"not a rosbag2 bag: b has no metadata\.yaml", {"b": bag_without_metadata}),
    Case("bag-truncated", ("evaluate", "b"), r"truncated bag: .*nominal\.mcap", {"b": bag_truncated}),
    Case("bag-not-mcap", ("evaluate", "b"), r"not an MCAP file: .*nominal\.mcap", {"b": bag_not_mcap}),
    Case("bag-flipped-200", ("evaluate", "b"), r"corrupt bag: b/nominal\.mcap: chunk \d+ \(log time .* s\) fails its CRC",
         {"b": bag_flipped(200)}),
    Case("bag-flipped-1", ("evaluate", "b"), r"corrupt bag: b/nominal\.mcap", {"b": bag_flipped(1)}),
    Case("bag-info-flipped", ("bag", "info", "b"), r"corrupt bag: b/nominal\.mcap: chunk \d+", {"b": bag_flipped(200)}),
    Case("bag-info-truncated", ("bag", "info", "b"), r"truncated bag", {"b": bag_truncated}),
    Case("bag-old-schema", ("evaluate", "b"), r"/lander/state was recorded with another mars_lander_msgs/msg/LanderState "
         r"layout \(no field 'buffer_rod_shift'", {"b": bag_old_schema}),
    Case("bag-unknown-topic-only", ("evaluate", "b"), r"has no messages on /lander/state \(topics: /clock\)",
         {"b": bag_only_unknown_topic}),
    Case("evaluate-set-no-equals", ("evaluate", "b", "--set", "sim.dt"), r"--set expects KEY=VALUE", {"b": _good_bag}),
    Case("evaluate-config-binary", ("evaluate", "b", "--config", "l.yaml"), r"l\.yaml: not a text file",
         {"b": _good_bag, "l.yaml": BINARY}),
    # --- CSV imports (import-csv) and recordings (diagnose) ---
    Case("csv-binary", ("import-csv", "r.csv", "out", "--setup", "s.yaml"), r"r\.csv",
         {"r.csv": BINARY, "s.yaml": SETUP}),
    Case("csv-setup-binary", ("import-csv", "r.csv", "out", "--setup", "s.yaml"), r"s\.yaml",
         {"r.csv": f"t,{CSV_COL}\n0.0,1.0\n0.1,1.0\n", "s.yaml": BINARY}),
    Case("csv-empty", ("import-csv", "r.csv", "out", "--setup", "s.yaml"), r"r\.csv", {"r.csv": "", "s.yaml": SETUP}),
    Case("csv-text-values", ("import-csv", "r.csv", "out", "--setup", "s.yaml"), r"r\.csv",
         {"r.csv": f"t,{CSV_COL}\n0.0,abc\n0.1,def\n", "s.yaml": SETUP}),
    Case("csv-unknown-column", ("import-csv", "r.csv", "out", "--setup", "s.yaml"), r"unknown column\(s\) imu\.colour",
         {"r.csv": "t,imu.colour\n0.0,1\n0.1,2\n", "s.yaml": SETUP}),
    Case("csv-setup-missing", ("import-csv", "r.csv", "out", "--setup", "s.yaml"), r"s\.yaml",
         {"r.csv": "t,imu.accel_x\n0.0,1.0\n"}),
    Case("diagnose-binary-bag", ("diagnose", "b.mcap"), r"b\.mcap", {"b.mcap": BINARY}),
    Case("diagnose-conditions-text", ("diagnose", "b", "--conditions", "v_x=fast"), r"--conditions: v_x = 'fast'",
         {"b": _good_bag}),
    # --- corpus ---
    Case("corpus-n-zero", ("corpus", "--n", "0", "--out", "c"), r"--n must be between 1 and"),
    Case("corpus-out-file", ("corpus", "--n", "1", "--out", "c"), r"--out c is a file", {"c": "x"}),
    Case("corpus-truth-effect-unknown", ("corpus", "--n", "1", "--out", "c", "--truth-effect", "no_such"),
         r"--truth-effect 'no_such': no such truth effect \(library: "),
    Case("benchmark-truth-effect-unknown", ("diagnose-benchmark", "--n", "1", "--out", "b", "--truth-effect", "no_such"),
         r"--truth-effect 'no_such': no such truth effect \(library: "),
]


def _materialise(tmp: Path, files: dict[str, FileSpec]) -> None:
    for name, spec in files.items():
        p = tmp / name
        p.parent.mkdir(parents=True, exist_ok=True)
        if isinstance(spec, bytes):
            p.write_bytes(spec)
        elif isinstance(spec, str):
            p.write_text(spec)
        else:
            spec(p)


def _hashes(tmp: Path) -> dict[str, str]:
    return {str(p.relative_to(tmp)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(tmp.rglob("*")) if p.is_file()}


DRIVER = r"""
import json, os, sys, time, traceback
from mars_lander_sim.cli.main import build_parser, main
build_parser()  # every cmd_* module imported once, before the forks
import mars_lander_sim.ros.bag_eval, mars_lander_sim.core.landing, mars_lander_terrain.generate  # noqa: E401
import mars_lander_terrain.io, mars_lander_sim.campaign.config, mars_lander_sim.diagnose.csv_import  # noqa: E401
import mars_lander_sim.campaign.runner, mars_lander_sim.campaign.report, mars_lander_sim.campaign.table  # noqa: E401
jobs = json.load(open(sys.argv[1]))
out = {}
for job in jobs:
    sys.stdout.flush(); sys.stderr.flush()
    t0 = time.monotonic()
    pid = os.fork()
    if pid == 0:
        code = 1
        try:
            os.chdir(job["cwd"])
            for fd, name in ((1, "stdout"), (2, "stderr")):
                f = os.open(os.path.join(job["io"], name), os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
                os.dup2(f, fd)
                os.close(f)
            sys.argv = ["mars-lander", *job["argv"]]
            code = main(job["argv"])
        except SystemExit as exc:
            code = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
        except BaseException:
            traceback.print_exc()
            code = 1
        finally:
            sys.stdout.flush(); sys.stderr.flush()
            os._exit(int(code or 0))
    deadline = time.monotonic() + job["timeout"]
    while True:
        done, status = os.waitpid(pid, os.WNOHANG)
        if done:
            code = os.waitstatus_to_exitcode(status)
            break
        if time.monotonic() > deadline:
            os.kill(pid, 9); os.waitpid(pid, 0); code = "timeout"
            break
        time.sleep(0.01)
    out[job["id"]] = {"code": code, "wall_s": round(time.monotonic() - t0, 2)}
json.dump(out, open(sys.argv[2], "w"))
"""
#: cases also run through the real executable (subprocess of `mars-lander` itself)
SPOT_CHECK = ("lander-gravity-bool", "preset-dense-rocks", "gen-out-exists", "bag-flipped-200", "bag-old-schema",
              "campaign-seed-bool", "tinfo-binary", "v-x-huge")


def _env() -> dict[str, str]:
    return {k: v for k, v in os.environ.items() if k not in ("MARS_LANDER_MAX_FEATURES", "MARS_LANDER_MAX_INDEX_CELLS")}


def _run_forked(cases: list[Case], base: Path) -> dict[str, dict[str, Any]]:
    jobs = []
    for case in cases:
        tmp = base / case.id
        tmp.mkdir()
        _materialise(tmp, case.files)
        io_dir = base / "_io" / case.id
        io_dir.mkdir(parents=True)
        jobs.append({"id": case.id, "argv": list(case.argv), "cwd": str(tmp), "io": str(io_dir), "timeout": 120})
    before = {c.id: _hashes(base / c.id) for c in cases}
    (base / "_io" / "jobs.json").write_text(json.dumps(jobs))
    res = subprocess.run([sys.executable, "-c", DRIVER, str(base / "_io" / "jobs.json"), str(base / "_io" / "out.json")],
                         capture_output=True, text=True, timeout=900, env=_env())
    assert res.returncode == 0, res.stderr[-3000:]
    codes = json.loads((base / "_io" / "out.json").read_text())
    out = {}
    for case in cases:
        io_dir = base / "_io" / case.id
        out[case.id] = {**codes[case.id], "stdout": (io_dir / "stdout").read_text(errors="replace"),
                        "stderr": (io_dir / "stderr").read_text(errors="replace"),
                        "before": before[case.id], "after": _hashes(base / case.id)}
    return out


def _run_exe(case: Case, base: Path) -> dict[str, Any]:
    tmp = base / case.id
    tmp.mkdir()
    _materialise(tmp, case.files)
    before = _hashes(tmp)
    t0 = time.monotonic()
    res = subprocess.run([EXE, *case.argv], cwd=tmp, capture_output=True, text=True, timeout=120, env=_env())
    return {"code": res.returncode, "stdout": res.stdout, "stderr": res.stderr, "before": before,
            "after": _hashes(tmp), "wall_s": round(time.monotonic() - t0, 2)}


@pytest.fixture(scope="module")
def results(tmp_path_factory: pytest.TempPathFactory) -> dict[str, dict[str, Any]]:
    done = _run_forked(CASES, tmp_path_factory.mktemp("bad"))
    if os.environ.get("BAD_INPUTS_REPORT"):
        Path(os.environ["BAD_INPUTS_REPORT"]).write_text(json.dumps(done, indent=1))
    return done


@pytest.fixture(scope="module")
def exe_results(tmp_path_factory: pytest.TempPathFactory) -> dict[str, dict[str, Any]]:
    base = tmp_path_factory.mktemp("bad_exe")
    spot = [c for c in CASES if c.id in SPOT_CHECK]
    with ThreadPoolExecutor(max_workers=2) as pool:
        return dict(zip((c.id for c in spot), pool.map(lambda c: _run_exe(c, base), spot)))


@pytest.mark.parametrize("case_id", SPOT_CHECK)
def test_the_real_executable_answers_alike(case_id: str, results: dict, exe_results: dict) -> None:
    a, b = results[case_id], exe_results[case_id]
    assert (b["code"], b["stderr"].replace(str(Path.cwd()), "")) == (a["code"], a["stderr"].replace(str(Path.cwd()), ""))


def _params() -> list[Any]:
    out = []
    for c in CASES:
        marks = [pytest.mark.xfail(strict=True, reason=f"owner: {c.owner}")] if c.owner else []
        out.append(pytest.param(c, id=c.id, marks=marks))
    return out


def test_the_corpus_is_large_enough() -> None:
    assert len(CASES) >= 60 and len({c.id for c in CASES}) == len(CASES)


@pytest.mark.parametrize("case", _params())
def test_bad_input_is_one_line(case: Case, results: dict[str, dict[str, Any]]) -> None:
    r = results[case.id]
    lines = [ln for ln in r["stderr"].splitlines() if ln.strip()]
    report = json.dumps({"code": r["code"], "wall_s": r["wall_s"], "stderr": r["stderr"][-1500:], "stdout": r["stdout"][-300:]}, indent=1)
    assert "Traceback" not in r["stderr"], report
    assert r["code"] == case.code, report
    assert len(lines) == 1, report
    assert lines[0].startswith("mars-lander: error: ") or lines[0].startswith("usage:") is False, report
    assert re.search(case.regex, lines[0]), report
    changed = {k for k in r["before"] if r["before"][k] != r["after"].get(k)}
    assert not changed, f"inputs changed: {sorted(changed)}"
    if not case.new_files_ok:
        new = sorted(set(r["after"]) - set(r["before"]))
        assert not new, f"files left behind by a refused command: {new}"


# --- node parameters checked without ROS (the pure functions the nodes call) ----------------
NODE_CASES = [
    ("terrain_node-size-huge", {"size_x": 1e7, "size_y": 1e7}, r"over the limit of 1,000,000 features"),
    ("terrain_node-preset-unknown", {"preset": "venus"}, r"unknown terrain preset 'venus'"),
    ("terrain_node-sampler-unknown", {"sampler": "fast"}, r"unknown sampler 'fast'"),
    ("terrain_node-seed-negative", {"seed": -1}, r"seed must be a non-negative integer"),
    ("terrain_node-slope-95", {"slope_deg": 95.0}, r"plane: need 0 <= alpha_s < pi/2"),
    ("terrain_node-file-binary", {"terrain_file": "BINARY"}, r"not a terrain file \(not an \.npz archive\)"),
    ("terrain_node-file-missing", {"terrain_file": "none.npz"}, r"none\.npz: file not found"),
]


@pytest.mark.parametrize("name, params, regex", NODE_CASES, ids=[c[0] for c in NODE_CASES])
def test_node_parameters_are_refused_in_one_line(tmp_path: Path, name: str, params: dict, regex: str) -> None:
    from mars_lander_terrain.errors import TerrainError
    from mars_lander_terrain.service import TerrainParams, build_terrain

    if params.get("terrain_file") == "BINARY":
        (tmp_path / "t.npz").write_bytes(BINARY)
        params = {**params, "terrain_file": str(tmp_path / "t.npz")}
    elif "terrain_file" in params:
        params = {**params, "terrain_file": str(tmp_path / params["terrain_file"])}
    with pytest.raises(TerrainError, match=regex) as info:
        build_terrain(TerrainParams(**params))
    assert "\n" not in str(info.value)
