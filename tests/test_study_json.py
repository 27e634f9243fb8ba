"""`--json FILE` of accuracy, shadowstudy and propstudy (docs/sun.md): every number the markdown
prints is in the JSON, the top-level rel_mae / flip are the default configuration's, the file is
written whole or not at all, and an unwritable path is one error line before any work.

No Mitsuba here: the dict builders run on synthetic results shaped as the study functions build them."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from baker.errors import DirlightError
from baker.props import DEFAULT_RESOLUTION
from baker.variant import Base
from dirlight import accuracy as studies
from dirlight.jsonout import check_writable, write_json
from lab import propstudy, shadowstudy

DEFAULT_MODE = str(Base.AD)  # the rows' default mode ("ad": scenes without a sun layer), as compare() names it

ROOT = Path(__file__).resolve().parent.parent
NUMBER = re.compile(r"\d+(?:\.\d+)?")


def _leaves(obj) -> list[float]:
    if isinstance(obj, dict):
        return [v for x in obj.values() for v in _leaves(x)]
    if isinstance(obj, list):
        return [v for x in obj for v in _leaves(x)]
    return [float(obj)] if isinstance(obj, (int, float)) and not isinstance(obj, bool) else []


def _printed_lines(md: str) -> list[str]:
    """The markdown's lines less the column headers and separators (whose digits are labels)."""
    lines = md.splitlines()
    return [s for i, s in enumerate(lines)
            if s.strip() and not s.startswith("|---") and not (i + 1 < len(lines) and lines[i + 1].startswith("|---"))]


def _assert_numbers_in(md: str, report: dict, tmp_path: Path) -> dict:
    """Write `report` as the CLI does, read it back, and find every printed number among its
    values (as printed: same decimals; memory in KiB; the tolerance in %)."""
    loaded = json.loads(write_json(tmp_path / "r.json", report).read_text())
    leaves = _leaves(loaded)
    cands = leaves + [v / 1024 for v in leaves] + [v * 100 for v in leaves]
    for line in _printed_lines(md):
        for tok in NUMBER.findall(line):
            d = len(tok.split(".")[1]) if "." in tok else 0
            ok = any(f"{v:.{d}f}" == tok for v in cands) if d else any(abs(v - int(tok)) < 1e-9 for v in cands)
            assert ok, f"{tok!r} of {line!r} is not in the JSON"
    return loaded


# ---------------------------------------------------------------- the shared writer
def test_write_json_plain_numbers_nan_null_and_atomic(tmp_path):
    path = tmp_path / "x.json"
    write_json(path, {"a": np.float32(0.5), "b": np.int64(3), "c": np.arange(3), "d": (1, np.nan), 4: np.inf,
                      "e": np.bool_(True), "f": None})
    assert json.loads(path.read_text()) == {"a": 0.5, "b": 3, "c": [0, 1, 2], "d": [1, None], "4": None,
                                            "e": True, "f": None}
    assert "NaN" not in path.read_text() and "Infinity" not in path.read_text()
    before = path.read_text()
    with pytest.raises(TypeError):
        write_json(path, {"bad": object()})
    assert path.read_text() == before  # the old file, whole
    assert sorted(p.name for p in tmp_path.iterdir()) == ["x.json"]  # no temporary left beside it
    assert os.stat(path).st_mode & 0o044  # readable by others as plain files are (not mkstemp's 0600)


def test_check_writable(tmp_path):
    check_writable(tmp_path / "new" / "deeper" / "x.json")  # missing folders are made
    assert (tmp_path / "new" / "deeper").is_dir() and not list((tmp_path / "new" / "deeper").iterdir())
    with pytest.raises(DirlightError, match="is a folder"):
        check_writable(tmp_path)
    with pytest.raises(DirlightError, match="cannot write there"):
        check_writable(Path("/proc/nope/x.json"))


# ---------------------------------------------------------------- accuracy
def _accuracy_rows(scenes, modes, noise_floor=True, seed=0) -> list[dict]:
    """Rows as accuracy_rows builds them: compare()'s dict + the bake's seconds and ray rate."""
    rng = np.random.default_rng(seed)
    rows = []
    for scene, cams in scenes:
        settings = {"samples": 128, "bounces": 3, "texel_density": 16.0}
        for cam in cams:
            for k, mode in enumerate(modes):
                r = {"scene": scene, "camera": cam, "mode": mode, "size": [64, 48], "spp": 256, "ssaa": 4,
                     "bytes_per_texel": 6 + 3 * k, "gpu_bytes_per_texel": 8 + 4 * k,
                     "rel_mae": float(rng.uniform(0.01, 0.3)), "rel_mse": float(rng.uniform(1e-4, 1e-2)),
                     "flip_mean": float(rng.uniform(0.02, 0.3)), "rel_mae_block4": float(rng.uniform(0.01, 0.2)),
                     "reference_seconds": 12.5, "bake_settings": settings}
                if noise_floor and k == 0:
                    r.update({"noise_floor_rel_mae": float(rng.uniform(0, 0.05)),
                              "noise_floor_flip": float(rng.uniform(0, 0.05)),
                              "noise_floor_rel_mae_block4": float(rng.uniform(0, 0.05))})
                r["bake_seconds"], r["rays_per_second"] = 3.25 + len(scene), 1.5e6
                rows.append(r)
    return rows


SCENES = [("alpha", ["front", "side"]), ("beta", ["inside"])]


@pytest.mark.parametrize("modes", [[DEFAULT_MODE], ["flat", DEFAULT_MODE, "sh"]])
def test_accuracy_json_holds_the_tables_and_the_worst_default_camera(tmp_path, modes):
    rows = _accuracy_rows(SCENES, modes)
    report = studies.accuracy_json(rows, ["alpha", "beta"], 256, 4)
    md = studies.modes_markdown(rows) if len(modes) > 1 else studies.accuracy_markdown(rows)
    loaded = _assert_numbers_in(md, report, tmp_path)
    if len(modes) > 1:  # the other table's numbers too
        _assert_numbers_in(studies.accuracy_markdown(rows), report, tmp_path)
    ad = [r for r in rows if r["mode"] == DEFAULT_MODE]
    assert loaded["rel_mae"] == max(r["rel_mae"] for r in ad)
    assert loaded["flip"] == max(r["flip_mean"] for r in ad)
    assert [(c["scene"], c["camera"]) for c in loaded["per_camera"]] == [("alpha", "front"), ("alpha", "side"),
                                                                       ("beta", "inside")]
    assert [c["flip"] for c in loaded["per_camera"]] == [r["flip_mean"] for r in ad]
    assert (loaded["scenes"], loaded["spp"], loaded["ssaa"], loaded["modes"]) == (["alpha", "beta"], 256, 4, modes)
    assert len(loaded["table"]) == len(rows)
    first = loaded["table"][0]
    assert first["noise_floor_rel_mae"] == rows[0]["noise_floor_rel_mae"]
    assert {"scene", "camera", "mode", "samples", "bounces", "texel_density", "bake_seconds", "bytes_per_texel",
            "gpu_bytes_per_texel", "rel_mae", "rel_mae_block4", "rel_mse", "flip", "noise_floor_flip"} <= set(first)
    if len(modes) > 1:
        assert loaded["table"][1]["noise_floor_rel_mae"] is None  # the noise floor is measured once per camera


def test_accuracy_json_without_the_default_mode_is_null():
    report = studies.accuracy_json(_accuracy_rows(SCENES, ["flat", "sh"]), ["alpha", "beta"], 256, 4)
    assert report["rel_mae"] is None and report["flip"] is None and report["per_camera"] == []


# ---------------------------------------------------------------- shadowstudy
def _shadow_result(cones=(2.0, 10.0, 20.0), default=(("exact", 10.0)), seed=1) -> dict:
    """As shadowstudy.study returns it (poses x ("none", exact, approx) x cones)."""
    rng = np.random.default_rng(seed)
    poses, pixels, rows = [0.5, 3.25, 7.0], [812, 640, 1203], []
    for k, t in enumerate(poses):
        rows.append({"pose": k, "time": t, "method": "none", "cone_deg": None, "rel_mae": float(rng.uniform(0.1, 0.3)),
                     "flip": float(rng.uniform(0.1, 0.3)), "pixels": pixels[k]})
        for method in ("exact", "approx"):
            for cone in cones:
                rows.append({"pose": k, "time": t, "method": method, "cone_deg": cone,
                             "rel_mae": float(rng.uniform(0.05, 0.3)), "flip": float(rng.uniform(0.05, 0.3)),
                             "pixels": pixels[k]})
    return {"scene": "yard", "camera": "view", "poses": poses, "pixels": pixels, "rows": rows, "shadow_scale": 2,
            "light": "dominant", "sun_deg": 2.0, "spp": 256, "ssaa": 4,
            "default": {"method": default[0], "cone_deg": default[1]}}


@pytest.mark.parametrize("default", [("exact", 10.0), ("approx", 20.0)])
def test_shadowstudy_json_holds_the_table_and_the_scene_default(tmp_path, default):
    result = _shadow_result(default=default)
    md = shadowstudy.markdown(result)
    loaded = _assert_numbers_in(md, shadowstudy.json_report(result), tmp_path)
    sel = [r for r in result["rows"] if (r["method"], r["cone_deg"]) == default]
    assert loaded["rel_mae"] == float(np.mean([r["rel_mae"] for r in sel]))
    assert loaded["flip"] == float(np.mean([r["flip"] for r in sel]))
    assert loaded["default"] == {"method": default[0], "cone_deg": default[1]}
    marked = [t for t in loaded["table"] if t["default"]]
    assert [(t["method"], t["cone_deg"]) for t in marked] == [default]
    assert f"| {default[0]} | {default[1]:g}°, the scene's |" in md and md.count("the scene's") == 1
    assert len(loaded["table"]) == 1 + 2 * 3 and loaded["table"][0]["method"] == "none"
    assert loaded["table"][0]["cone_deg"] is None
    assert [p["pixels"] for p in loaded["poses"]] == result["pixels"]
    assert (loaded["spp"], loaded["ssaa"], loaded["shadow_scale"], loaded["sun_deg"]) == (256, 4, 2, 2.0)
    for b in loaded["best"]:  # the "best cone" line's pick: the lowest mean of its method
        assert b["rel_mae"] == min(t["rel_mae"] for t in loaded["table"] if t["method"] == b["method"])


def test_shadowstudy_json_of_a_default_cone_not_studied_is_null():
    report = shadowstudy.json_report(_shadow_result(default=("exact", 12.0)))
    assert report["rel_mae"] is None and report["flip"] is None and not any(t["default"] for t in report["table"])


# ---------------------------------------------------------------- propstudy
def _prop_result(resolutions=(8, DEFAULT_RESOLUTION), counts=(1, 4), sun=True, seed=2) -> dict:
    """As propstudy.study returns it: placements x (none, volumes, sphere sets[, volumes with light = sun]),
    the pass timings, and each resolution's cells and bake seconds."""
    rng = np.random.default_rng(seed)
    keys = [("none", None)] + [("volume", r) for r in resolutions] + [("spheres", k) for k in counts]
    keys += [("sun", r) for r in resolutions] if sun else []
    cells = {r: [r, r - 1, r - 2] for r in resolutions}
    times, pixels, rows = [0.0, 4.5, 9.0], [410, 388, 502], []
    for i, t in enumerate(times):
        for kind, key in keys:
            nbytes = np.int64(2 * np.prod(cells[key])) if kind in ("volume", "sun") else (48 * key if kind == "spheres" else 0)
            rows.append({"placement": i, "time": t, "kind": kind, "key": key, "bytes": nbytes,
                         "rel_mae": float(rng.uniform(0.1, 1.5)), "flip": float(rng.uniform(0.1, 0.6)), "pixels": pixels[i]})
    timing = [{"kind": k, "key": key, "props_ms": float(rng.uniform(1, 50)) if k == "volume" else 0.0,
               "occluders_ms": float(rng.uniform(1, 50)), "gbuffer_ms": float(rng.uniform(1, 9))}
              for k, key in keys[1:] if k != "sun"]
    timing.append({"kind": "coverage sphere", "key": 1, "props_ms": 0.0, "occluders_ms": 17.25, "gbuffer_ms": 3.5})
    return {"scene": "yard", "camera": "table", "times": times, "pixels": pixels, "rows": rows, "cone_deg": None,
            "timing": timing, "bake_seconds": {r: 0.01 * r for r in resolutions}, "spp": 256, "ssaa": 4, "rays": 64,
            "cells": cells}


def test_propstudy_json_holds_the_table_and_the_default_resolution(tmp_path):
    result = _prop_result()
    md = propstudy.markdown(result)
    loaded = _assert_numbers_in(md, propstudy.json_report(result), tmp_path)
    sel = [r for r in result["rows"] if (r["kind"], r["key"]) == ("volume", DEFAULT_RESOLUTION)]
    assert loaded["rel_mae"] == float(np.mean([r["rel_mae"] for r in sel]))
    assert loaded["flip"] == float(np.mean([r["flip"] for r in sel]))
    assert loaded["default"] == {"kind": "volume", "resolution": DEFAULT_RESOLUTION}
    assert [(t["kind"], t["resolution"], t["spheres"]) for t in loaded["table"]] == [
        ("none", None, None), ("volume", 8, None), ("volume", DEFAULT_RESOLUTION, None), ("spheres", None, 1),
        ("spheres", None, 4)]
    assert [t["default"] for t in loaded["table"]] == [False, False, True, False, False]
    assert md.count(", the default") == 1 and f"volume {DEFAULT_RESOLUTION} (" in md
    sun = [r for r in result["rows"] if (r["kind"], r["key"]) == ("sun", 8)]
    assert loaded["table"][1]["sun_rel_mae"] == float(np.mean([r["rel_mae"] for r in sun]))
    assert loaded["table"][3]["pass_ms"] == result["timing"][2]["props_ms"] + result["timing"][2]["occluders_ms"]
    assert loaded["coverage_sphere"] == {"occluders_ms": 17.25, "gbuffer_ms": 3.5}
    assert loaded["picks"] == {"dominant": propstudy.pick_resolution(result, "volume"),
                               "sun": propstudy.pick_resolution(result, "sun")}
    assert (loaded["spp"], loaded["ssaa"], loaded["rays"], loaded["pass_size"]) == (256, 4, 64, list(propstudy.TIME_SIZE))
    # --chart-with reads these files: its summary is the study's own
    assert propstudy.summary(loaded) == json.loads(json.dumps(propstudy.summary(result), default=int))


def test_propstudy_json_without_the_default_resolution_or_timing():
    result = _prop_result(resolutions=(4, 8), sun=False)
    result["timing"] = []
    report = propstudy.json_report(result)
    assert report["rel_mae"] is None and report["flip"] is None
    assert report["coverage_sphere"] is None and all(t["pass_ms"] is None for t in report["table"])
    assert all(t["sun_rel_mae"] is None for t in report["table"])


# ---------------------------------------------------------------- the CLI
@pytest.mark.parametrize("command,scene", [(("accuracy",), "cornell"), (("study", "shadowstudy"), "courtyard"),
                                           (("study", "propstudy"), "courtyard")])
def test_unwritable_json_is_one_error_line_before_any_work(command, scene):
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    r = subprocess.run([sys.executable, "-m", "dirlight", *command, str(ROOT / "assets" / "scenes" / scene / "scene.toml"),
                        "--json", "/proc/nope/x.json"], capture_output=True, text=True, env=env, cwd=ROOT, timeout=60)
    assert r.returncode == 2, r.stderr
    lines = r.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith("dirlight: error: --json /proc/nope/x.json: cannot write there ("), r.stderr
    assert r.stdout == ""
