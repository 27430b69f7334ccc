"""Hand-built player clips for the browser tests (format: docs/interfaces.md, version 1).

A walking stick figure made by direct kinematics of a sagittal gait (not by the `stimuli`
package), so the player can be tested independently of the motion pipeline.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

POINTS: tuple[str, ...] = (
    "Hips",
    "Spine",
    "Chest",
    "Neck",
    "Head",
    "Head_end",
    "LeftShoulder",
    "LeftElbow",
    "LeftWrist",
    "LeftHand_end",
    "RightShoulder",
    "RightElbow",
    "RightWrist",
    "RightHand_end",
    "LeftUpLeg",
    "LeftLeg",
    "LeftFoot",
    "LeftToe_end",
    "RightUpLeg",
    "RightLeg",
    "RightFoot",
    "RightToe_end",
)
_I = {name: k for k, name in enumerate(POINTS)}
_BONES: tuple[tuple[str, str, float], ...] = (
    ("Hips", "Spine", 0.10),
    ("Spine", "Chest", 0.11),
    ("Chest", "Neck", 0.05),
    ("Neck", "Head", 0.045),
    ("Head", "Head_end", 0.10),
    ("Chest", "LeftShoulder", 0.045),
    ("LeftShoulder", "LeftElbow", 0.045),
    ("LeftElbow", "LeftWrist", 0.038),
    ("LeftWrist", "LeftHand_end", 0.03),
    ("Chest", "RightShoulder", 0.045),
    ("RightShoulder", "RightElbow", 0.045),
    ("RightElbow", "RightWrist", 0.038),
    ("RightWrist", "RightHand_end", 0.03),
    ("Hips", "LeftUpLeg", 0.08),
    ("LeftUpLeg", "LeftLeg", 0.065),
    ("LeftLeg", "LeftFoot", 0.05),
    ("LeftFoot", "LeftToe_end", 0.04),
    ("Hips", "RightUpLeg", 0.08),
    ("RightUpLeg", "RightLeg", 0.065),
    ("RightLeg", "RightFoot", 0.05),
    ("RightFoot", "RightToe_end", 0.04),
)
THIGH_M, SHIN_M, FOOT_M = 0.45, 0.43, 0.15
UPPER_ARM_M, FOREARM_M, HAND_M = 0.29, 0.26, 0.08


def _down(angle: NDArray[np.float64]) -> NDArray[np.float64]:
    """Unit vectors (N, 3) pointing down, swung forward (+x) by ``angle`` radians."""
    return np.stack([np.sin(angle), -np.cos(angle), np.zeros_like(angle)], axis=1)


def walk_positions(
    n_frames: int = 180, fps: float = 30.0, speed_m_s: float = 1.2
) -> NDArray[np.float64]:
    """World positions (n_frames, len(POINTS), 3), metres, y up, walking along +x.

    The figure faces +x, so its left side is -z (left = up x forward in a right-handed frame).
    """
    t = np.arange(n_frames) / fps
    stride_s = 1.1
    phase = 2.0 * math.pi * t / stride_s
    pos = np.zeros((n_frames, len(POINTS), 3))
    hips = np.stack([speed_m_s * t, 0.92 + 0.02 * np.cos(2.0 * phase), np.zeros_like(t)], axis=1)
    up = np.array([0.0, 1.0, 0.0])
    lean = 0.05
    spine_dir = np.array([math.sin(lean), math.cos(lean), 0.0])
    pos[:, _I["Hips"]] = hips
    pos[:, _I["Spine"]] = hips + 0.20 * spine_dir
    pos[:, _I["Chest"]] = pos[:, _I["Spine"]] + 0.25 * spine_dir
    pos[:, _I["Neck"]] = pos[:, _I["Chest"]] + 0.10 * spine_dir
    pos[:, _I["Head"]] = pos[:, _I["Neck"]] + 0.08 * up
    pos[:, _I["Head_end"]] = pos[:, _I["Head"]] + 0.20 * up
    for side, sign, offset in (("Left", -1.0, 0.0), ("Right", 1.0, math.pi)):
        lateral = np.array([0.0, 0.0, sign])
        swing = phase + offset
        hip = hips + 0.09 * lateral
        thigh_angle = 0.42 * np.sin(swing)
        knee_flex = 0.15 + 0.55 * np.clip(np.sin(swing + 1.2), 0.0, None)
        knee = hip + THIGH_M * _down(thigh_angle)
        ankle = knee + SHIN_M * _down(thigh_angle - knee_flex)
        toe = ankle + FOOT_M * _down(thigh_angle - knee_flex + 0.5 * math.pi + 0.1)
        pos[:, _I[f"{side}UpLeg"]] = hip
        pos[:, _I[f"{side}Leg"]] = knee
        pos[:, _I[f"{side}Foot"]] = ankle
        pos[:, _I[f"{side}Toe_end"]] = toe
        shoulder = pos[:, _I["Chest"]] + 0.19 * lateral - 0.02 * up
        arm_angle = -0.35 * np.sin(swing)
        elbow = shoulder + UPPER_ARM_M * _down(arm_angle) + 0.03 * lateral
        wrist = elbow + FOREARM_M * _down(arm_angle + 0.35 + 0.15 * np.sin(swing + math.pi))
        hand = wrist + HAND_M * _down(arm_angle + 0.4)
        pos[:, _I[f"{side}Shoulder"]] = shoulder
        pos[:, _I[f"{side}Elbow"]] = elbow
        pos[:, _I[f"{side}Wrist"]] = wrist
        pos[:, _I[f"{side}Hand_end"]] = hand
    # put the lowest point of the whole clip on the floor (y = 0)
    pos[:, :, 1] -= pos[:, :, 1].min()
    return pos


def clip_from_positions(
    clip_id: str, positions: NDArray[np.float64], fps: float = 30.0
) -> dict[str, Any]:
    """A version 1 player clip for ``positions`` (N, len(POINTS), 3) in metres."""
    n = positions.shape[0]
    rounded = np.round(positions, 4)
    return {
        "format": "transition-study/player-clip",
        "version": 1,
        "clip_id": clip_id,
        "fps": fps,
        "n_frames": n,
        "duration_s": n / fps,
        "units": "m",
        "up_axis": "y",
        "points": list(POINTS),
        "bones": [[_I[a], _I[b]] for a, b, _ in _BONES],
        "bone_radius_m": [r for _, _, r in _BONES],
        "frames": [[float(v) for v in row.reshape(-1)] for row in rounded],
        "bounds": {
            "min": [float(v) for v in rounded.reshape(-1, 3).min(axis=0)],
            "max": [float(v) for v in rounded.reshape(-1, 3).max(axis=0)],
        },
    }


def walking_clip(
    clip_id: str = "test-walk", n_frames: int = 180, fps: float = 30.0
) -> dict[str, Any]:
    """A walking figure: ``n_frames`` frames at ``fps`` (default 6 s at 30 fps)."""
    return clip_from_positions(clip_id, walk_positions(n_frames, fps), fps)
