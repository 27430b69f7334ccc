"""The tidy tables of SPEC §6 (``responses``, ``participants``) and their codebook."""

from __future__ import annotations

import csv
import json
from collections.abc import Iterable
from dataclasses import dataclass
from datetime import datetime, timedelta
from pathlib import Path
from typing import Any, Literal

from sqlalchemy import ColumnElement, select, true
from sqlalchemy.orm import Session

from app.storage.models import (
    Assignment,
    Participant,
    Playback,
    Response,
    ScreeningAnswer,
    Stimulus,
    Study,
    utcnow,
)
from app.study.catalog import get_study
from app.study.flow import At, clip_places, parse_at
from app.study.study_file import StudyConfig
from stimuli.csv_cells import spreadsheet_safe

Format = Literal["csv", "json"]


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

_PARTICIPANT_FIXED: tuple[Column, ...] = (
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
    Column("exclusion_reason", "str or empty", "", "the screening answers that ended the session"),
    Column(
        "recruiter_source",
        "str",
        "prolific, label, anonymous, preview",
        "how the link identified the participant",
    ),
    Column(
        "recruiter_label_hash",
        "str or empty",
        "64 hex digits",
        "HMAC-SHA256 of the recruiter's participant id keyed with the server secret; "
        "for de-duplication only",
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


def _playback_places(config: StudyConfig) -> list[tuple[str, At]]:
    """``(column prefix, place)`` per clip place: ``clip_1``, ..., ``pair2_clip_1``, ..."""
    return [(at.key.replace("-", "_"), at) for at in clip_places(len(config.pair_ids))]


def participant_columns(config: StudyConfig) -> tuple[Column, ...]:
    """The participants table's columns for a study (screening and playback columns vary)."""
    screening = tuple(
        Column(f"screening_{q.id}", "str or empty", ", ".join(q.options), q.text)
        for q in config.screening
    )
    playback = tuple(
        col
        for name, _ in _playback_places(config)
        for col in (
            Column(f"{name}_plays", "int", ">= 0", f"playthroughs recorded at {name}"),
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
    return _PARTICIPANT_FIXED + screening + playback


def _cohort(include_pilot: bool) -> ColumnElement[bool]:
    """The participants an export covers: pilot sessions only when asked for."""
    return true() if include_pilot else Participant.pilot.is_(False)


def _iso(value: datetime | None) -> str | None:
    if value is None:
        return None
    return value.isoformat(timespec="milliseconds").replace("+00:00", "Z")


def response_rows(
    session: Session, study_id: str, *, include_pilot: bool = False, include_excluded: bool = False
) -> list[dict[str, Any]]:
    """One row per answered item, columns exactly :data:`RESPONSE_COLUMNS` (pilot sessions
    and excluded participants' answers left out unless asked for; the ``participants``
    table still lists the excluded, with their status and reason)."""
    _, config = get_study(session, study_id)
    orders = {g.number: g.pair_order for g in config.design()}
    stimuli = {
        s.id: s for s in session.scalars(select(Stimulus).where(Stimulus.study_id == study_id))
    }
    rows = session.execute(
        select(Response, Participant)
        .join(Participant, Participant.id == Response.participant_id)
        .where(Participant.study_id == study_id)
        .where(_cohort(include_pilot))
        .where(true() if include_excluded else Participant.status != "excluded")
        .order_by(Response.answered_at, Response.id)
    ).all()
    out = []
    for response, participant in rows:
        stim = stimuli.get(response.stimulus_id) if response.stimulus_id else None
        at = parse_at(response.step)
        block = at.block if at is not None else 0
        pair_order = orders.get(participant.group, ())
        out.append(
            {
                "study_id": study_id,
                "participant_id": participant.id,
                "group": participant.group,
                "order": participant.order,
                "position": response.position,
                "pair_id": pair_order[block] if block < len(pair_order) else None,
                "session_position": (
                    None if response.position is None else 2 * block + response.position
                ),
                "stimulus_id": stim.label if stim else None,
                "cost_function": stim.cost_function if stim else None,
                "item_id": response.item_id,
                "item_kind": response.item_kind,
                "rating": response.rating,
                "rating_raw": response.rating_raw,
                "rt_ms": response.rt_ms,
                "answered_at": _iso(response.answered_at),
            }
        )
    return out


def reported_status(p: Participant, now: datetime, timeout: timedelta) -> str:
    """``completed``, ``in_progress``, ``abandoned`` (idle past the timeout) or ``excluded``."""
    if p.status == "in_progress" and p.last_seen_at < now - timeout:
        return "abandoned"
    return p.status


def participant_rows(
    session: Session, study_id: str, *, now: datetime | None = None, include_pilot: bool = False
) -> list[dict[str, Any]]:
    """One row per participant, columns exactly :func:`participant_columns` (pilot sessions
    left out unless ``include_pilot``)."""
    _, config = get_study(session, study_id)
    now = now or utcnow()
    timeout = timedelta(minutes=config.abandonment_timeout_minutes)
    participants = list(
        session.scalars(
            select(Participant)
            .where(Participant.study_id == study_id)
            .where(_cohort(include_pilot))
            .order_by(Participant.started_at, Participant.id)
        )
    )
    ids = [p.id for p in participants]
    screening: dict[str, dict[str, str]] = {}
    for a in session.scalars(
        select(ScreeningAnswer).where(ScreeningAnswer.participant_id.in_(ids))
    ):
        screening.setdefault(a.participant_id, {})[a.question_id] = a.answer
    playbacks: dict[str, list[Playback]] = {}
    for pb in session.scalars(
        select(Playback).where(Playback.participant_id.in_(ids)).order_by(Playback.id)
    ):
        playbacks.setdefault(pb.participant_id, []).append(pb)

    reasons = {
        a.participant_id: a.reason
        for a in session.scalars(select(Assignment).where(Assignment.study_id == study_id))
    }
    rows = []
    for p in participants:
        pbs = playbacks.get(p.id, [])
        last_screen = pbs[-1].screen if pbs else {}
        row: dict[str, Any] = {
            "study_id": study_id,
            "participant_id": p.id,
            "group": p.group,
            "order": p.order,
            "status": reported_status(p, now, timeout),
            "started_at": _iso(p.started_at),
            "completed_at": _iso(p.completed_at),
            "exclusion_reason": p.exclusion_reason,
            "recruiter_source": p.recruiter_source,
            "recruiter_label_hash": p.recruiter_label_hash,
            "assignment_reason": reasons.get(p.id, ""),
            "user_agent": p.user_agent,
            "screen_width": last_screen.get("width"),
            "screen_height": last_screen.get("height"),
            "device_pixel_ratio": last_screen.get("device_pixel_ratio"),
        }
        for q in config.screening:
            row[f"screening_{q.id}"] = screening.get(p.id, {}).get(q.id)
        for name, place in _playback_places(config):
            at_step = [pb for pb in pbs if pb.step == place.key]
            first = next((pb for pb in at_step if pb.complete), None)
            row[f"{name}_plays"] = len(at_step)
            row[f"{name}_frames_drawn"] = first.frames_drawn if first else None
            row[f"{name}_frames_dropped"] = first.frames_dropped if first else None
        rows.append(row)
    return rows


def _sources(manifest: dict[str, Any]) -> list[dict[str, Any]]:
    """The BVH files (with SHA-256) the study's clips were cut from."""
    records = manifest.get("motions") or {}
    found = [
        {"file": r.get("file"), "sha256": r.get("sha256"), "motion": name}
        for name, r in records.items()
        if isinstance(r, dict) and r.get("sha256")
    ]
    for entry in manifest.get("clips") or []:  # a stimulus set's own record of its sources
        for side in ("source_a", "source_b"):
            src = entry.get(side) or {}
            if src.get("sha256") and not any(f["sha256"] == src["sha256"] for f in found):
                found.append(
                    {"file": src.get("file"), "sha256": src["sha256"], "motion": src.get("name")}
                )
    return found


def design_description(config: StudyConfig, manifest: dict[str, Any]) -> dict[str, Any]:
    """The design in words and as data: pairs, groups (version order x pair order), sources."""
    groups = config.design()
    n = len(config.pair_ids)
    if n == 1:
        text = (
            "One stimulus pair; two order groups (between subjects): group 1 sees the "
            "original-weights clip first, group 2 the optimized-weights clip first."
        )
    else:
        text = (
            f"{n} stimulus pairs; every participant sees both versions of every pair. Pair "
            "order follows a row of a balanced Latin square (Williams design), crossed with "
            f"the two version orders (the same for all pairs of a session): {len(groups)} "
            "groups, filled by balanced random assignment. session_position counts the rated "
            "clips of a session (examples not counted)."
        )
    return {
        "description": text,
        "pairs": config.pair_ids,
        "groups": [
            {"group": g.number, "order": g.order, "pair_order": list(g.pair_order)} for g in groups
        ],
        "stimulus_set": manifest.get("stimulus_set"),
        "sources": _sources(manifest),
    }


def codebook(study: Study, config: StudyConfig) -> dict[str, Any]:
    """Every exported column with type, allowed values and meaning, plus the study file."""

    def table(columns: Iterable[Column]) -> list[dict[str, str]]:
        return [
            {"name": c.name, "type": c.type, "allowed": c.allowed, "meaning": c.meaning}
            for c in columns
        ]

    return {
        "study": {
            "id": study.id,
            "title": study.title,
            "source_path": study.source_path,
            "config_sha256": study.config_sha256,
            "definition": study.config,
            "stimuli_manifest": study.manifest,
        },
        "design": design_description(config, study.manifest or {}),
        "items": [item.model_dump() for item in config.items],
        "tables": {
            "responses": table(RESPONSE_COLUMNS),
            "participants": table(participant_columns(config)),
        },
        "notes": [
            "CSV files are UTF-8 with a header row; empty cells are missing values.",
            "JSON files hold the same records as lists of objects (null for missing).",
            "Times are ISO 8601 in UTC.",
            "No recruiter id is exported; recruiter_label_hash cannot be reversed "
            "without the server secret.",
        ],
    }


def codebook_markdown(book: dict[str, Any]) -> str:
    """The codebook as Markdown."""
    study = book["study"]
    lines = [
        f"# Codebook: {study['title']} (`{study['id']}`)",
        "",
        f"Study file: `{study['source_path']}` "
        f"(sha256 of the validated definition `{study['config_sha256']}`).",
        "",
    ]
    design = book.get("design") or {}
    if design:
        lines += ["## Design", "", design["description"], ""]
        lines += ["| group | order | pair order |", "|---|---|---|"]
        lines += [
            f"| {g['group']} | {g['order']} | {', '.join(g['pair_order'])} |"
            for g in design["groups"]
        ]
        lines.append("")
        if design["sources"]:
            lines += ["Source files:", ""]
            lines += [f"- `{f['file']}` (sha256 `{f['sha256']}`)" for f in design["sources"]]
            lines.append("")
        if design.get("stimulus_set"):
            record = design["stimulus_set"]
            lines += [
                f"Stimulus set: `{record['manifest']}` (sha256 `{record['manifest_sha256']}`), "
                f"clips shown: {', '.join(sorted(record['clips_shown']))}.",
                "",
            ]
    for name, columns in book["tables"].items():
        lines += [f"## `{name}`", "", "| column | type | allowed | meaning |", "|---|---|---|---|"]
        lines += [
            f"| `{c['name']}` | {c['type']} | {c['allowed']} | {c['meaning']} |" for c in columns
        ]
        lines.append("")
    lines += ["## Items", "", "| item_id | kind | text | anchors 0..4 |", "|---|---|---|---|"]
    lines += [
        f"| `{i['id']}` | {i['kind']} | {i['text']} | {' / '.join(i['anchors'])} |"
        for i in book["items"]
    ]
    lines += ["", "## Notes", ""] + [f"- {n}" for n in book["notes"]] + [""]
    return "\n".join(lines)


def _write_csv(path: Path, columns: Iterable[Column], rows: list[dict[str, Any]]) -> None:
    names = [c.name for c in columns]
    with path.open("w", encoding="utf-8", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=names, extrasaction="raise")
        writer.writeheader()
        for row in rows:
            writer.writerow({k: spreadsheet_safe(v) for k, v in row.items()})


def write_export(
    session: Session,
    study_id: str,
    out_dir: Path,
    fmt: Format,
    *,
    include_pilot: bool = False,
    include_excluded: bool = False,
) -> list[Path]:
    """Write ``responses``, ``participants`` (CSV or JSON) and the codebook into ``out_dir``
    (pilot sessions left out unless ``include_pilot``; the answers of excluded participants
    left out of ``responses`` unless ``include_excluded``)."""
    study, config = get_study(session, study_id)
    out_dir.mkdir(parents=True, exist_ok=True)
    responses = response_rows(
        session, study_id, include_pilot=include_pilot, include_excluded=include_excluded
    )
    participants = participant_rows(session, study_id, include_pilot=include_pilot)
    written = []
    if fmt == "csv":
        _write_csv(out_dir / "responses.csv", RESPONSE_COLUMNS, responses)
        _write_csv(out_dir / "participants.csv", participant_columns(config), participants)
        written += [out_dir / "responses.csv", out_dir / "participants.csv"]
    else:
        for name, rows in (("responses", responses), ("participants", participants)):
            path = out_dir / f"{name}.json"
            path.write_text(json.dumps(rows, indent=1, ensure_ascii=False) + "\n", encoding="utf-8")
            written.append(path)
    book = codebook(study, config)
    (out_dir / "codebook.json").write_text(
        json.dumps(book, indent=2, ensure_ascii=False) + "\n", encoding="utf-8"
    )
    (out_dir / "codebook.md").write_text(codebook_markdown(book), encoding="utf-8")
    return [*written, out_dir / "codebook.json", out_dir / "codebook.md"]
