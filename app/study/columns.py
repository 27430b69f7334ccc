"""The columns of the exported tables as the codebook describes them: ``responses`` whole, and
the fixed part of ``participants`` (its screening and per-clip columns depend on the study:
:func:`app.study.export.participant_columns`)."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True, slots=True)
class Column:
    name: str
    type: str
    allowed: str
    meaning: str


RESPONSE_COLUMNS: tuple[Column, ...] = (
    Column("study_id", "str", "", "the study's id"),
    Column(
        "participant_id", "str", "", "pseudonymous id made by the server (never the recruiter's id)"
    ),
    Column(
        "group",
        "int",
        "1, 2 (several pairs: 1 .. number of design groups)",
        "order group (a cell of the design; see the codebook's design)",
    ),
    Column("order", "str", "original_first, optimized_first", "what the group saw first"),
    Column(
        "position",
        "int or empty",
        "1, 2, empty",
        "which sequence of its pair the item was asked after; empty for comparison items",
    ),
    Column("pair_id", "str", "", "the stimulus pair (motion) the item is about"),
    Column(
        "session_position",
        "int or empty",
        "1 .. 2 x number of pairs, empty",
        "the rated clip's position among the session's rated clips (examples not counted); "
        "empty for comparison items",
    ),
    Column(
        "stimulus_id",
        "str or empty",
        "",
        "the clip rated (pair id and cost function); empty for comparisons",
    ),
    Column(
        "cost_function",
        "str or empty",
        "original, optimized, empty",
        "the weight set whose transition the clip shows",
    ),
    Column(
        "item_id",
        "str",
        "",
        "the questionnaire item, e.g. quality, natural, realistic, noticeable, "
        "looks_better, more_natural",
    ),
    Column("item_kind", "str", "rating, comparison", "per-sequence rating, or direct comparison"),
    Column(
        "rating",
        "int",
        "0..4",
        "the answer; comparisons coded optimized relative to original "
        "(0 = optimized much worse ... 4 = much better), whatever the order shown",
    ),
    Column(
        "rating_raw",
        "int",
        "0..4",
        "as the participant answered it (for comparisons: second relative to first)",
    ),
    Column("rt_ms", "int", ">= 0", "time from the item being shown to the answer, milliseconds"),
    Column("answered_at", "ISO 8601 UTC", "", "when the server committed the answer"),
)

PARTICIPANT_FIXED: tuple[Column, ...] = (
    Column("study_id", "str", "", "the study's id"),
    Column("participant_id", "str", "", "pseudonymous id made by the server"),
    Column("group", "int", "1, 2", "order group"),
    Column("order", "str", "original_first, optimized_first", "what the group saw first"),
    Column(
        "status",
        "str",
        "completed, in_progress, abandoned, excluded",
        "state at export time; abandoned = in progress but idle longer than the "
        "study's abandonment timeout",
    ),
    Column("started_at", "ISO 8601 UTC", "", "when the session was created"),
    Column("completed_at", "ISO 8601 UTC or empty", "", "when the last answer was committed"),
    Column(
        "exclusion_reason",
        "str or empty",
        "",
        "why the session ended early: the screening answers, the participant's withdrawal "
        "or the experimenter's reason",
    ),
    Column(
        "exit_path",
        "str or empty",
        "completed, screened_out, withdrawn, excluded, empty",
        "how the session ended (excluded = by the experimenter); empty while in progress",
    ),
    Column(
        "exit_code",
        "str or empty",
        "",
        "the code the exit page showed for that path (study file [completion]); empty when "
        "the path has none or redirects instead",
    ),
    Column(
        "recruiter_source",
        "str",
        "prolific, label, anonymous, preview",
        "how the link identified the participant",
    ),
    Column(
        "prolific_pid",
        "str or empty",
        "",
        "PROLIFIC_PID from the link, as given (Prolific needs it to approve, reject and pay); "
        "empty when the study file sets recruitment.store_recruiter_ids = false",
    ),
    Column("prolific_study_id", "str or empty", "", "STUDY_ID from the link, as given"),
    Column(
        "prolific_session_id",
        "str or empty",
        "",
        "SESSION_ID from the link at enrolment, as given",
    ),
    Column(
        "participant_label",
        "str or empty",
        "",
        "the link's participant= id, as given (non-Prolific recruitment)",
    ),
    Column(
        "recruiter_label_hash",
        "str or empty",
        "64 hex digits",
        "HMAC-SHA256 of the recruiter's participant id keyed with the server secret; "
        "for de-duplication only",
    ),
    Column(
        "browser_switches",
        "int",
        ">= 0",
        "how often the recruiter id's link took the session over in another browser (the "
        "previous browser's token then stopped working)",
    ),
    Column("assignment_reason", "str", "", "the group counts seen when the group was chosen"),
    Column("user_agent", "str or empty", "", "the browser's user agent (as sent at arrival)"),
    Column("screen_width", "int or empty", "", "screen width in CSS pixels (last playback record)"),
    Column(
        "screen_height", "int or empty", "", "screen height in CSS pixels (last playback record)"
    ),
    Column(
        "device_pixel_ratio",
        "float or empty",
        "",
        "device pixels per CSS pixel (last playback record)",
    ),
)
