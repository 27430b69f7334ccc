"""The study form of the dashboard as data: what its fields show for a study definition and
the definition a submitted form makes.

The form edits a *base* definition: the paper's template (``app/studies/demo.toml``) for a
new study, or the draft being edited. Fields the form does not show (screening questions,
the examples, the abandonment timeout, ...) keep the base's values, so a draft made from an
uploaded file loses nothing when it is edited here. Texts: paragraphs are separated by blank
lines; instruction pages by a line holding only ``---``, each page's first line its title."""

from __future__ import annotations

import re
import tomllib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from sqlalchemy import select
from sqlalchemy.orm import Session

from app.errors import InvalidResponseError
from app.settings import PACKAGED_DEMO_STUDY
from app.storage.models import Job, LibraryMotion
from app.study.study_file import StudyConfig

PAGE_BREAK = "---"
GENERATED_KINDS: tuple[tuple[str, str, int, float], ...] = (
    ("dance", "Generated dance (the demo's pair)", 7, 15.0),
    ("walk", "Generated walk", 7, 15.0),
    ("run", "Generated run", 7, 15.0),
    ("gesture", "Generated gesture", 7, 15.0),
)
KEEP = "keep"


def paper_template() -> dict[str, Any]:
    """The paper's protocol (the packaged demo study) as a study mapping, defaults filled in."""
    data = tomllib.loads(PACKAGED_DEMO_STUDY.read_text(encoding="utf-8"))
    return StudyConfig.model_validate(data).model_dump(mode="json", exclude_none=True)


@dataclass(frozen=True, slots=True)
class StimulusOption:
    """One entry of the stimulus-set dropdown: its form value, label and study-file part."""

    value: str
    label: str
    fragment: dict[str, Any]


def stimulus_options(session: Session, base: Mapping[str, Any]) -> list[StimulusOption]:
    """The stimulus choices: the base's own stimuli, generated motions, and (when the study
    file model takes a stimulus set) the dashboard's finished stimulus-set jobs."""
    options = [StimulusOption(KEEP, "As in the study: " + describe_stimuli(base), {})]
    for kind, label, seed, duration in GENERATED_KINDS:
        generated = {"kind": kind, "seed": seed, "duration_s": duration}
        options.append(
            StimulusOption(
                f"generated:{kind}",
                f"{label} (seed {seed}, {duration:g} s)",
                {"pairs": [{"id": kind, "motion": generated}]},
            )
        )
    for row in session.scalars(select(LibraryMotion).order_by(LibraryMotion.name)):
        options.append(
            StimulusOption(
                f"bvh:{row.name}",
                f"BVH from the motion library: {row.name} ({row.n_frames} frames "
                f"at {row.fps:g} fps), original vs optimized weights",
                {"pairs": [{"id": pair_slug(row.name), "motion": {"file": _library(row)}}]},
            )
        )
    for job in session.scalars(
        select(Job)
        .where(Job.kind == "stimuli", Job.status == "done")
        .order_by(Job.created_at.desc())
    ):
        options.append(
            StimulusOption(
                f"set:{job.id}",
                f"Stimulus set of job {job.id} ({job.params.get('motion', '?')}, fitted weights)",
                {"stimuli": stimulus_set_path(job.id), "pairs": []},
            )
        )
    return options


def stimulus_set_path(job_id: str) -> str:
    """A dashboard stimulus set's manifest, relative to a dashboard study file."""
    return f"../stimulus_sets/{job_id}/manifest.json"


def _library(motion: LibraryMotion) -> str:
    return f"../library/{motion.file_name}"  # the study files live in data_dir/studies


def pair_slug(name: str) -> str:
    """A stimulus pair id made from a motion's name (lower case, 1-48 of a-z0-9_-)."""
    slug = re.sub(r"[^a-z0-9_-]+", "-", name.lower()).strip("-_") or "motion"
    return (slug if slug[0].isalpha() else "m-" + slug)[:48]


def describe_stimuli(data: Mapping[str, Any]) -> str:
    """A short description of a definition's stimuli (``pair dance: generated dance, seed 7``)."""
    if data.get("stimuli"):
        return f"stimulus set {data['stimuli']}"
    parts = []
    for pair in data.get("pairs", []):
        motion = pair.get("motion", {})
        what = (
            f"BVH {motion['file']}"
            if "file" in motion
            else f"generated {motion.get('kind')}, seed {motion.get('seed', 0)}"
        )
        parts.append(f"pair {pair.get('id')}: {what}")
    return "; ".join(parts) or "none"


def item_choices(base: Mapping[str, Any]) -> list[dict[str, Any]]:
    """The paper template's items, then any other item of the base, each once."""
    seen: dict[str, dict[str, Any]] = {}
    for item in [*paper_template()["items"], *base.get("items", [])]:
        seen.setdefault(item["id"], item)
    return list(seen.values())


def _paragraphs(text: str) -> list[str]:
    blocks = re.split(r"\n\s*\n", text.replace("\r\n", "\n").strip())
    return [
        " ".join(line.strip() for line in b.splitlines() if line.strip())
        for b in blocks
        if b.strip()
    ]


def _pages(text: str) -> list[dict[str, Any]]:
    pages = []
    for chunk in re.split(r"(?m)^\s*---\s*$", text.replace("\r\n", "\n")):
        lines = chunk.strip().splitlines()
        if not lines:
            continue
        pages.append({"title": lines[0].strip(), "paragraphs": _paragraphs("\n".join(lines[1:]))})
    return pages


def form_values(data: Mapping[str, Any], *, target_n: int | None = None) -> dict[str, Any]:
    """The form fields' values for a study mapping."""
    completion = data.get("completion", {})
    return {
        "id": data.get("id", ""),
        "title": data.get("title", ""),
        "contact": data.get("contact", ""),
        "consent": "\n\n".join(data.get("consent", {}).get("paragraphs", [])),
        "instructions": f"\n{PAGE_BREAK}\n".join(
            "\n".join([p["title"], "", "\n\n".join(p["paragraphs"])])
            for p in data.get("instructions", [])
        ),
        "sequence_intro": "\n\n".join(data.get("sequence_intro", [])),
        "completion_code": completion.get("code") or "",
        "redirect_url": completion.get("redirect_url") or "",
        "screened_out_code": completion.get("screened_out_code") or "",
        "screened_out_redirect_url": completion.get("screened_out_redirect_url") or "",
        "items": [i["id"] for i in data.get("items", [])],
        "stimuli": KEEP,
        "target_n": "" if target_n is None else str(target_n),
    }


def _optional(value: str) -> str | None:
    return value.strip() or None


def study_from_form(
    fields: Mapping[str, str],
    chosen_items: Sequence[str],
    base: Mapping[str, Any],
    options: Sequence[StimulusOption],
) -> dict[str, Any]:
    """The study mapping a submitted form makes over ``base`` (validated by the caller)."""
    data: dict[str, Any] = {
        k: v for k, v in base.items() if k not in ("consent", "completion", "items")
    }
    data["id"] = fields.get("id", "").strip()
    data["title"] = fields.get("title", "").strip()
    data["contact"] = fields.get("contact", "").strip()
    data["consent"] = {
        **base.get("consent", {}),
        "paragraphs": _paragraphs(fields.get("consent", "")),
    }
    data["instructions"] = _pages(fields.get("instructions", ""))
    data["sequence_intro"] = _paragraphs(fields.get("sequence_intro", ""))
    completion = {
        "code": _optional(fields.get("completion_code", "")),
        "redirect_url": _optional(fields.get("redirect_url", "")),
        "screened_out_code": _optional(fields.get("screened_out_code", "")),
        "screened_out_redirect_url": _optional(fields.get("screened_out_redirect_url", "")),
    }
    data["completion"] = {k: v for k, v in completion.items() if v is not None}
    by_id = {i["id"]: i for i in item_choices(base)}
    unknown = [i for i in chosen_items if i not in by_id]
    if unknown:
        raise InvalidResponseError(
            f"items: unknown item(s) {unknown}",
            errors=[{"field": "items", "message": "not an item of the template", "given": unknown}],
            slug="bad-study-form",
        )
    data["items"] = [by_id[i] for i in by_id if i in chosen_items]
    choice = fields.get("stimuli", KEEP)
    option = next((o for o in options if o.value == choice), None)
    if option is None:
        raise InvalidResponseError(
            f"stimuli: {choice!r} is not one of the offered stimulus sets",
            errors=[{"field": "stimuli", "message": "not offered", "given": choice}],
            slug="bad-study-form",
        )
    data.update(option.fragment)
    if option.fragment.get("pairs"):
        data.pop("stimuli", None)
    template = paper_template()
    for example in ("example_walk", "example_bad"):
        # the examples' own motion (the template's generated ones when there is none): a
        # dashboard stimulus set has no example clips, and pairs need the examples' motion
        shown = dict(data.get(example) or template[example])
        if option.value != KEEP:
            shown.setdefault("motion", template[example]["motion"])
        data[example] = shown
    return data


def target_from_form(value: str | None) -> int | None:
    """The target-N field as a number (blank: no target); InvalidResponseError otherwise."""
    value = (value or "").strip()
    if not value:
        return None
    if not (value.isascii() and value.isdigit()):
        raise InvalidResponseError(
            f"target_n: {value!r} is not a whole number of participants",
            errors=[{"field": "target_n", "message": "not a whole number", "given": value}],
            slug="bad-target",
        )
    return int(value)
