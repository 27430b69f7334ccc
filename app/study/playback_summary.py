"""Per clip place and participant: play starts, complete playthroughs, partial plays and frames
drawn/dropped, and the flags the dashboard and the ``participants`` export show.

Clip places are :class:`app.study.flow.At` keys (``clip_1``, ``pair2-clip_1``, ...), so every
clip of a several-pairs study has its own counts; export columns are named by the key with
``_`` for ``-`` (``pair2_clip_1_play_starts``)."""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field

from sqlalchemy import select
from sqlalchemy.orm import Session

from app.storage.models import Playback, PlayStart
from app.study.columns import Column
from app.study.flow import At, clip_places
from app.study.study_file import StudyConfig

DROPPED_FLAG_FRACTION = 0.10  # flag a session when more than 10 % of its frames were dropped


@dataclass(slots=True)
class StepPlays:
    """What happened at one clip place of one participant."""

    starts: int = 0
    records: int = 0  # playthroughs the player reported (complete or not)
    completions: int = 0
    first_drawn: int | None = None  # frames of the first complete playthrough
    first_dropped: int | None = None
    drawn: int = 0  # frames over every reported playthrough
    dropped: int = 0

    @property
    def partial(self) -> int:
        """Plays that never completed: starts (or reports) beyond the complete playthroughs."""
        return max(self.starts, self.records) - self.completions


@dataclass(slots=True)
class PlaySummary:
    """One participant's plays at every clip place (by :attr:`At.key`), and the two flags."""

    steps: dict[str, StepPlays] = field(default_factory=dict)

    def at(self, place: At) -> StepPlays:
        """The plays at ``place`` (empty when nothing happened there)."""
        return self.steps.get(place.key, StepPlays())

    @property
    def partial_plays(self) -> int:
        return sum(s.partial for s in self.steps.values())

    @property
    def dropped_fraction(self) -> float | None:
        """Frames dropped / frames due over every reported playthrough (None: no report)."""
        drawn = sum(s.drawn for s in self.steps.values())
        dropped = sum(s.dropped for s in self.steps.values())
        return dropped / (drawn + dropped) if drawn + dropped else None

    @property
    def flag_partial_plays(self) -> bool:
        return self.partial_plays > 0

    @property
    def flag_dropped_frames(self) -> bool:
        fraction = self.dropped_fraction
        return fraction is not None and fraction > DROPPED_FLAG_FRACTION


def play_summaries(session: Session, participant_ids: Iterable[str]) -> dict[str, PlaySummary]:
    """A :class:`PlaySummary` per participant id (every id present, empty when nothing played)."""
    ids = list(participant_ids)
    out = {pid: PlaySummary() for pid in ids}
    for pid, key in session.execute(
        select(PlayStart.participant_id, PlayStart.step).where(PlayStart.participant_id.in_(ids))
    ):
        out[pid].steps.setdefault(key, StepPlays()).starts += 1
    columns = (
        Playback.participant_id,
        Playback.step,
        Playback.frames_drawn,
        Playback.frames_dropped,
        Playback.complete,
    )  # rows, not objects: the dashboard's enrolment poll reads every playback of a study
    for pb in session.execute(
        select(*columns).where(Playback.participant_id.in_(ids)).order_by(Playback.id)
    ):
        plays = out[pb.participant_id].steps.setdefault(pb.step, StepPlays())
        plays.records += 1
        plays.drawn += pb.frames_drawn
        plays.dropped += pb.frames_dropped
        if pb.complete:
            plays.completions += 1
            if plays.first_drawn is None:
                plays.first_drawn, plays.first_dropped = pb.frames_drawn, pb.frames_dropped
    return out


def playback_places(config: StudyConfig) -> list[tuple[str, At]]:
    """``(column prefix, place)`` per clip place: ``clip_1``, ..., ``pair2_clip_1``, ..."""
    return [(at.key.replace("-", "_"), at) for at in clip_places(len(config.pair_ids))]


def playback_columns(config: StudyConfig) -> tuple[Column, ...]:
    """The per-clip-place columns of the ``participants`` table."""
    return tuple(
        col
        for name, _ in playback_places(config)
        for col in (
            Column(
                f"{name}_play_starts",
                "int",
                ">= 0",
                f"presses of Play recorded by the server at {name}",
            ),
            Column(
                f"{name}_plays",
                "int",
                ">= 0",
                f"playthroughs the player reported at {name} (complete or not)",
            ),
            Column(f"{name}_completions", "int", ">= 0", f"complete playthroughs at {name}"),
            Column(
                f"{name}_partial_plays",
                "int",
                ">= 0",
                f"plays at {name} that never completed (starts or reports beyond "
                "the complete playthroughs)",
            ),
            Column(
                f"{name}_frames_drawn",
                "int or empty",
                ">= 0",
                f"frames drawn in the first complete playthrough at {name}",
            ),
            Column(
                f"{name}_frames_dropped",
                "int or empty",
                ">= 0",
                f"frames dropped in the first complete playthrough at {name}",
            ),
        )
    )


FLAG_COLUMNS: tuple[Column, ...] = (
    Column(
        "partial_plays",
        "int",
        ">= 0",
        "plays over all clips that never completed (Play pressed, then a reload or a closed "
        "tab, or a playthrough reported incomplete)",
    ),
    Column(
        "dropped_fraction",
        "float or empty",
        "0..1",
        "frames dropped / frames due over every reported playthrough; empty when none",
    ),
    Column("flag_partial_plays", "bool", "true, false", "partial_plays > 0"),
    Column(
        "flag_dropped_frames",
        "bool",
        "true, false",
        f"dropped_fraction > {DROPPED_FLAG_FRACTION:g} (the animation did not play smoothly)",
    ),
)
