"""``transition-study reproduce`` on a few real files (symlinked, never copied)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from app.cli import main

SUBSET = (
    "dataset-1_walk_normal_001.bvh",
    "dataset-1_walk_sad_001.bvh",
    "dataset-1_run_happy_001.bvh",
    "dataset-1_bow_normal_001.bvh",
    "cmu_60_01_salsa_scaled.bvh",
)


@pytest.mark.mocap
def test_reproduce_on_a_subset(mocap_dir: Path, tmp_path: Path) -> None:
    lib = tmp_path / "lib"
    lib.mkdir()
    for name in SUBSET:
        if not (mocap_dir / name).is_file():
            pytest.skip(reason=f"{name} not in {mocap_dir}")
        (lib / name).symlink_to((mocap_dir / name).resolve())
    out = tmp_path / "out"
    assert main(["reproduce", str(lib), "--out", str(out)]) == 0
    r = json.loads((out / "results.json").read_text(encoding="utf-8"))
    assert r["input"]["held_out"] == "cmu_60_01_salsa_scaled"
    assert r["labels"]["n"] >= 30
    assert r["labels"]["n_good"] > 0
    assert r["labels"]["n_bad"] > 0
    assert 0.5 < r["fit"]["auc_fitted"] <= 1.0
    assert 0.5 < r["fit"]["auc_original"] <= 1.0
    assert r["loo"]["median"] == 0
    assert r["transfer"]["identical"] >= r["transfer"]["n"] // 2
    clips = {c["clip_id"]: c for c in r["stimuli"]["clips"]}
    assert set(clips) >= {"original", "optimized", "fitted", "example-walk", "example-egregious"}
    assert all(c["n_frames"] == 180 for c in clips.values())
    man = json.loads((out / "stimuli" / "manifest.json").read_text(encoding="utf-8"))
    assert all(len(c["source_a"]["sha256"]) == 64 for c in man["clips"])
    assert (out / "report.html").stat().st_size > 1000
