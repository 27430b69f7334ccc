"""Candidate transitions for labelling: cheap local minima and clearly expensive cuts.

A person (or the reference rater, :mod:`stimuli.rater`) labels candidates good or bad; the
fit (:mod:`stimuli.fitting`) needs both kinds, and candidates that would trivially share the
metric's view would make the fit circular, so the candidates mix

- ``local-min``: the ``per_pair`` best local minima of the Lee cost under the ORIGINAL weights
  (what a motion graph would offer: mostly good, some bad), and
- ``high-cost``: random admissible cells from the most expensive quarter of the same matrix
  (clearly bad cuts), and ``random``: uniformly random admissible cells,

over clip pairs spread across motion kinds (each clip with itself, neighbours of the same
kind, and one pair per two kinds), skipping pairs whose skeletons differ. Every candidate
leaves ``context_s`` before ``i`` and from ``j`` and the rater's window on both sides.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Mapping, Sequence
from typing import NamedTuple

import numpy as np

from stimuli.cost import cost_matrix
from stimuli.motion import Motion
from stimuli.search import admissible_mask, local_minima
from stimuli.weights import ORIGINAL, WeightSet

KINDS: tuple[str, ...] = ("walk", "run", "dash", "dance", "salsa", "gesture")
_GESTURES = ("bye", "guide", "call", "respond", "bow", "wave", "gesture", "point")


class Candidate(NamedTuple):
    """A candidate transition A[i] -> B[j] and why it was proposed."""

    clip_a: str
    i: int
    clip_b: str
    j: int
    reason: str


def motion_kind(name: str) -> str:
    """The motion kind a clip name suggests: ``walk``, ``run``, ``dash``, ``dance``, ``salsa``,
    ``gesture`` or ``other`` (first keyword found in the lower-case name)."""
    low = name.lower()
    for kind in ("walk", "dash", "run", "dance", "salsa"):
        if kind in low:
            return kind
    if any(g in low for g in _GESTURES):
        return "gesture"
    return "other"


def clip_pairs(motions: Mapping[str, Motion]) -> list[tuple[str, str]]:
    """Clip pairs spread over kinds: every clip with itself, each clip with the next of its
    kind, and the first clips of every two kinds (both directions), same skeletons only."""
    names = sorted(motions)
    by_kind: dict[str, list[str]] = {}
    for n in names:
        by_kind.setdefault(motion_kind(n), []).append(n)
    pairs: list[tuple[str, str]] = [(n, n) for n in names]
    for group in by_kind.values():
        if len(group) > 1:
            pairs += [(group[k], group[(k + 1) % len(group)]) for k in range(len(group))]
    for ka, kb in itertools.combinations(sorted(by_kind), 2):
        a, b = by_kind[ka][0], by_kind[kb][0]
        pairs += [(a, b), (b, a)]
    out: list[tuple[str, str]] = []
    for a, b in pairs:
        ma, mb = motions[a], motions[b]
        same = ma.skeleton.same_structure(mb.skeleton) and ma.fps == mb.fps
        if same and (a, b) not in out:
            out.append((a, b))
    return out


def propose_candidates(
    motions: Mapping[str, Motion],
    *,
    per_pair: int = 3,
    high_per_pair: int = 1,
    random_per_pair: int = 1,
    pairs: Sequence[tuple[str, str]] | None = None,
    weights: WeightSet = ORIGINAL,
    context_s: float = 0.3,
    min_gap_s: float = 0.5,
    window_frames: int = 2,
    seed: int = 0,
    progress: Callable[[int, int], None] | None = None,
) -> list[Candidate]:
    """Candidate transitions to label (see the module docstring).

    Parameters
    ----------
    motions
        The library (name -> motion, one frame rate).
    per_pair
        Local minima per clip pair (lowest original cost first; 3x3 neighbourhood).
    high_per_pair, random_per_pair
        Random cells from the top cost quartile, and uniformly random cells, per pair.
    pairs
        The clip pairs (default :func:`clip_pairs`).
    weights
        The cost the local minima are taken under (ORIGINAL: the metric being improved).
    context_s, min_gap_s
        Admissibility, seconds (:func:`stimuli.search.admissible_mask`); short so that the
        short Bandai gestures contribute.
    window_frames
        Frames the rater needs on each side of ``i`` and ``j``.
    seed
        Seed of the random cells.
    progress
        ``progress(done, total)`` after each pair.

    Returns
    -------
    list of Candidate
        Distinct ``(clip_a, i, clip_b, j)``, in pair order.
    """
    rng = np.random.default_rng(seed)
    todo = list(pairs) if pairs is not None else clip_pairs(motions)
    out: list[Candidate] = []
    seen: set[tuple[str, int, str, int]] = set()
    w = int(window_frames)
    for k, (na, nb) in enumerate(todo):
        a, b = motions[na], motions[nb]
        same = na == nb
        mask = admissible_mask(
            a.n_frames, b.n_frames, a.fps, context_s=context_s, min_gap_s=min_gap_s, same_clip=same
        )
        mask[:w, :] = False
        mask[max(0, a.n_frames - w) :, :] = False
        mask[:, :w] = False
        mask[:, max(0, b.n_frames - w) :] = False
        if not mask.any():
            if progress is not None:
                progress(k + 1, len(todo))
            continue
        d = cost_matrix(a, None if same else b, weights=weights)
        found: list[Candidate] = []
        for rank, (i, j, c) in enumerate(local_minima(d, k=per_pair, mask=mask), start=1):
            found.append(Candidate(na, i, nb, j, f"local-min #{rank} ({weights.name} {c:.4g})"))
        cells = np.flatnonzero(mask)
        costs = d.ravel()[cells]
        top = cells[costs >= np.quantile(costs, 0.75)]
        for flat in rng.choice(top, size=min(high_per_pair, top.size), replace=False):
            i, j = divmod(int(flat), d.shape[1])
            found.append(Candidate(na, i, nb, j, f"high-cost ({weights.name} {d[i, j]:.4g})"))
        for flat in rng.choice(cells, size=min(random_per_pair, cells.size), replace=False):
            i, j = divmod(int(flat), d.shape[1])
            found.append(Candidate(na, i, nb, j, f"random ({weights.name} {d[i, j]:.4g})"))
        for cand in found:
            key = (cand.clip_a, cand.i, cand.clip_b, cand.j)
            if key not in seen:
                seen.add(key)
                out.append(cand)
        if progress is not None:
            progress(k + 1, len(todo))
    return out
