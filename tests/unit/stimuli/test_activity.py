"""Idle trimming: the still start and end of a take are found and cut off."""

from __future__ import annotations

import numpy as np
import pytest

from stimuli.activity import active_span, joint_speed, trim_idle
from stimuli.errors import StimuliError
from stimuli.synthetic import synthetic_motion


def _with_idle(still_s: float = 2.0):
    walk = synthetic_motion("walk", seed=3, duration_s=4.0)
    n = round(still_s * walk.fps)
    t = np.concatenate(
        [
            np.repeat(walk.translations[:1], n, 0),
            walk.translations,
            np.repeat(walk.translations[-1:], n, 0),
        ]
    )
    r = np.concatenate(
        [np.repeat(walk.rotations[:1], n, 0), walk.rotations, np.repeat(walk.rotations[-1:], n, 0)]
    )
    return walk, walk.with_frames(t, r), n


def test_joint_speed_is_zero_when_still_and_walking_speed_otherwise() -> None:
    _, padded, n = _with_idle()
    speed = joint_speed(padded)
    assert np.all(speed[: n - 1] == 0.0)
    # a 1.3 m/s walk: the mean joint speed is of the order of the walking speed
    assert 0.8 < float(np.median(speed[n + 5 : -n - 5])) < 2.5


def test_active_span_finds_the_moving_part_and_trim_names_it() -> None:
    walk, padded, n = _with_idle()
    start, end = active_span(padded)
    # the smoothing window (1 s) may reach half a window into the still parts
    assert n - 16 <= start <= n + 1
    assert padded.n_frames - n - 1 <= end <= padded.n_frames - n + 16
    trimmed = trim_idle(padded)
    assert trimmed.n_frames == end - start
    assert trimmed.name.endswith(f"[{start}:{end}]")
    np.testing.assert_array_equal(trimmed.rotations, padded.rotations[start:end])
    assert trim_idle(walk) is walk  # nothing to cut


def test_still_motion_is_a_clear_error() -> None:
    walk, padded, n = _with_idle()
    still = padded[:n]
    with pytest.raises(StimuliError, match=r"never moves faster than 0\.15 m/s"):
        active_span(still)
    with pytest.raises(StimuliError, match="min_speed_mps must be >= 0"):
        active_span(walk, min_speed_mps=-1.0)
