"""Every real BVH file in ../shared/mocap: loads as the README says, round-trips, maps roles."""

from __future__ import annotations

import functools
from pathlib import Path

import numpy as np
import numpy.typing as npt
import pytest
from numpy.testing import assert_allclose

from stimuli import Motion, Role, load_bvh, map_roles, resample, save_bvh

pytestmark = pytest.mark.mocap

FloatArray = npt.NDArray[np.float64]

# the README's table: file -> (fps, frames, joints)
README_TABLE: dict[str, tuple[float, int, int]] = {
    "dataset-1_walk_normal_001.bvh": (30, 195, 22),
    "dataset-1_walk_happy_001.bvh": (30, 213, 22),
    "dataset-1_walk_sad_001.bvh": (30, 347, 22),
    "dataset-1_walk_proud_001.bvh": (30, 331, 22),
    "dataset-1_walk_tired_001.bvh": (30, 247, 22),
    "dataset-1_walk_old_001.bvh": (30, 285, 22),
    "dataset-1_walk_feminine_001.bvh": (30, 277, 22),
    "dataset-1_walk_masculinity_001.bvh": (30, 165, 22),
    "dataset-1_run_happy_001.bvh": (30, 140, 22),
    "dataset-1_run_proud_001.bvh": (30, 141, 22),
    "dataset-1_run_sad_001.bvh": (30, 141, 22),
    "dataset-1_run_tired_001.bvh": (30, 133, 22),
    "dataset-1_dash_happy_001.bvh": (30, 117, 22),
    "dataset-1_dance-short_normal_001.bvh": (30, 1901, 22),
    "dataset-1_bye_normal_001.bvh": (30, 111, 22),
    "dataset-1_byebye_normal_001.bvh": (30, 121, 22),
    "dataset-1_guide_normal_001.bvh": (30, 86, 22),
    "dataset-1_call_normal_001.bvh": (30, 171, 22),
    "dataset-1_respond_normal_001.bvh": (30, 106, 22),
    "dataset-1_bow_normal_001.bvh": (30, 138, 22),
    "cmu_60_01_salsa_scaled.bvh": (120, 2242, 43),
}
FILES = sorted(README_TABLE)
BANDAI = [f for f in FILES if f.startswith("dataset-1_")]
CMU = "cmu_60_01_salsa_scaled.bvh"

PAPER_ROLES = {
    Role.PELVIS,
    Role.SPINE,
    Role.CHEST,
    Role.NECK,
    Role.HEAD,
    *(
        Role(f"{g}_{s}")
        for g in ("shoulder", "elbow", "wrist", "hip", "knee", "ankle")
        for s in "lr"
    ),
}


@functools.cache
def _load(path: str) -> Motion:
    return load_bvh(path)


@functools.cache
def _text(path: str) -> str:
    return Path(path).read_text(encoding="utf-8")


def _motion(mocap_dir: Path, name: str) -> Motion:
    return _load(str(mocap_dir / name))


def _raw_channels(text: str) -> FloatArray:
    """Every number after the Frame Time line, by plain ``str.split`` (not stimuli.bvh)."""
    lines = text.replace("\r\n", "\n").split("\n")
    start = next(k for k, line in enumerate(lines) if line.strip().lower().startswith("frame time"))
    return np.array(" ".join(lines[start + 1 :]).split(), dtype=np.float64)


def test_directory_holds_the_readme_files(mocap_files: list[Path]) -> None:
    assert [p.name for p in mocap_files] == FILES


@pytest.mark.parametrize("name", FILES)
def test_loads_with_readme_counts(mocap_dir: Path, name: str) -> None:
    fps, frames, joints = README_TABLE[name]
    m = _motion(mocap_dir, name)
    assert (m.fps, m.n_frames, m.n_joints) == (fps, frames, joints)
    assert sum(len(c) for c in m.skeleton.channels) == 132  # both skeletons: 132 per frame
    assert m.name == name.removesuffix(".bvh")
    assert m.unit_m == (1.0 if name == CMU else 0.01)  # the unit guess


@pytest.mark.parametrize("name", BANDAI)
def test_bandai_units_and_bone_lengths(mocap_dir: Path, name: str) -> None:
    m = _motion(mocap_dir, name)
    sk = m.skeleton
    hips, head = sk.index("Hips"), sk.index("Head")
    assert m.root_index == hips
    pos = m.world_positions()
    assert 0.8 < pos[0, hips, 1] < 1.0  # hips about 0.9 m up: the centimetre guess
    # rest pose, Hips -> Spine -> Chest -> Neck -> Head: about 0.48 m (0.95 if doubled)
    rest = sum(sk.offsets[sk.index(j)] for j in ("Spine", "Chest", "Neck", "Head"))
    assert 0.3 < np.linalg.norm(rest) < 0.8
    assert np.all(np.linalg.norm(pos[:, head] - pos[:, hips], axis=-1) < 0.8)
    # every bone below the hips keeps its OFFSET length in every frame (the position channels
    # repeat the OFFSET to ~1e-7 m): position channels replace it, they are not added to it
    for k, parent in enumerate(sk.parents):
        if parent < 0 or k == hips:
            continue
        length = np.linalg.norm(pos[:, k] - pos[:, parent], axis=-1)
        assert_allclose(length, np.linalg.norm(sk.offsets[k]), rtol=0, atol=1e-6)


@pytest.mark.parametrize("name", FILES)
def test_round_trip(mocap_dir: Path, name: str) -> None:
    """load -> save_bvh -> load, compared two ways.

    Channels: every number after the ``Frame Time`` line of the original file against the
    number at the same place in save_bvh's text (both parsed with plain ``str.split``), to
    1e-6: position channels (file units) directly, rotation channels (degrees) modulo 360,
    i.e. the difference wrapped into [-180, 180). Quaternions: every joint of every frame of
    the reloaded motion against the first load, to 1e-9 up to sign.
    """
    m = _motion(mocap_dir, name)
    text = save_bvh(m)
    original, saved = _raw_channels(_text(str(mocap_dir / name))), _raw_channels(text)
    assert original.shape == saved.shape == (m.n_frames * 132,)
    is_rotation = np.concatenate(
        [[c.endswith("rotation") for c in cs] for cs in m.skeleton.channels]
    )
    is_rotation = np.tile(is_rotation, m.n_frames)
    diff = saved - original
    diff[is_rotation] = (diff[is_rotation] + 180.0) % 360.0 - 180.0
    assert_allclose(diff, 0.0, rtol=0, atol=1e-6)
    # the only differences of whole turns are a file's +180 written as -180
    turned = np.abs(saved - original) > 1e-6
    assert np.all(np.abs(original[turned]) == 180.0)

    again = load_bvh(text)
    dots = np.abs(np.sum(again.rotations * m.rotations, axis=-1))
    sign = np.where(np.sum(again.rotations * m.rotations, axis=-1) < 0, -1.0, 1.0)[..., None]
    assert_allclose(again.rotations * sign, m.rotations, rtol=0, atol=1e-9)
    assert_allclose(dots, 1.0, rtol=0, atol=1e-12)
    assert_allclose(again.translations, m.translations, rtol=0, atol=1e-12)
    assert again.skeleton == m.skeleton or again.skeleton.same_structure(m.skeleton)
    assert_allclose(again.skeleton.offsets, m.skeleton.offsets, rtol=1e-12, atol=0)
    assert (again.fps, again.unit_m) == (m.fps, m.unit_m)


@pytest.mark.parametrize("name", FILES)
def test_roles(mocap_dir: Path, name: str) -> None:
    m = _motion(mocap_dir, name)
    assert set(m.roles.values()) >= PAPER_ROLES
    # the roles read off the hierarchy are exactly the names' (pinned in test_roles.py)
    assert m.roles == map_roles(m.joint_names)
    assert m.role_notes == ()
    if name == CMU:
        assert m.unmapped_joints == ["rButtock", "lButtock"]
        assert m.joint_names[m.root_index] == "hip"
    else:
        assert m.unmapped_joints == ["joint_Root"]
        assert m.joint_names[m.root_index] == "Hips"


def test_cmu_at_30_fps_is_every_4th_frame(mocap_dir: Path) -> None:
    m = _motion(mocap_dir, CMU)
    out = resample(m, 30.0)
    assert (out.fps, out.n_frames) == (30.0, 561)
    assert_allclose(out.rotations, m.rotations[::4], rtol=0, atol=1e-9)
    assert_allclose(out.translations, m.translations[::4], rtol=0, atol=1e-9)
