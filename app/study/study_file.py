"""The study definition: a TOML file validated with pydantic (errors name the field)."""

from __future__ import annotations

import hashlib
import json
import tomllib
from pathlib import Path
from typing import Annotated, Any, Literal, Self

from pydantic import BaseModel, ConfigDict, Field, HttpUrl, ValidationError, model_validator

Slug = Annotated[str, Field(pattern=r"^[a-z][a-z0-9_-]{0,63}$")]
Order = Literal["original_first", "optimized_first"]
MotionKind = Literal["walk", "run", "dance", "gesture"]


class StudyFileError(ValueError):
    """A study file is missing, is not TOML, or does not validate (names the field)."""


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class Page(_Strict):
    title: str = Field(min_length=1)
    paragraphs: list[str] = Field(min_length=1)


class ConsentPage(Page):
    agree_label: str = "I agree to take part"


class ScreeningQuestion(_Strict):
    id: Slug
    text: str = Field(min_length=1)
    # screening_answers.answer is VARCHAR(64)
    options: list[Annotated[str, Field(min_length=1, max_length=64)]] = Field(min_length=2)
    exclude_if: list[str] = Field(default_factory=list)

    @model_validator(mode="after")
    def _exclusions_are_options(self) -> Self:
        unknown = [o for o in self.exclude_if if o not in self.options]
        if unknown:
            raise ValueError(
                f"exclude_if of screening question {self.id!r} names {unknown}, "
                f"which are not among its options {self.options}"
            )
        return self


class MotionSpec(_Strict):
    kind: MotionKind
    seed: int = 0
    duration_s: float = Field(default=12.0, gt=6.0, le=600.0)
    fps: float = Field(default=30.0, gt=0.0, le=240.0)


class ExampleClip(_Strict):
    motion: MotionSpec
    title: str
    paragraphs: list[str] = Field(min_length=1)


class StimulusPair(_Strict):
    id: Slug
    motion: MotionSpec
    second_motion: MotionSpec | None = None
    nu: float = Field(default=1.0, ge=0.0)
    context_s: float = Field(default=3.0, gt=0.0)
    min_gap_s: float = Field(default=1.0, ge=0.0)


class OrderGroup(_Strict):
    number: Literal[1, 2]
    order: Order


class Item(_Strict):
    id: Slug
    kind: Literal["rating", "comparison"]
    text: str = Field(min_length=1)
    anchors: list[str] = Field(min_length=5, max_length=5)


class Completion(_Strict):
    """What a participant gets at the end: a code or a redirect; a screened-out participant
    (excluded at screening) may get their own code or redirect (Prolific's "screened out")."""

    code: str | None = Field(default=None, min_length=1, max_length=64)
    redirect_url: HttpUrl | None = None
    screened_out_code: str | None = Field(default=None, min_length=1, max_length=64)
    screened_out_redirect_url: HttpUrl | None = None

    @model_validator(mode="after")
    def _one_of(self) -> Self:
        if (self.code is None) == (self.redirect_url is None):
            raise ValueError("give exactly one of completion.code or completion.redirect_url")
        if self.screened_out_code is not None and self.screened_out_redirect_url is not None:
            raise ValueError(
                "give at most one of completion.screened_out_code or "
                "completion.screened_out_redirect_url"
            )
        return self


class Recruitment(_Strict):
    allow_anonymous: bool = True


class StudyConfig(_Strict):
    """A validated study file (SPEC §3): everything the participant flow needs."""

    id: Slug
    title: str = Field(min_length=1, max_length=200)  # studies.title is VARCHAR(200)
    contact: str = Field(min_length=1)
    replays_allowed: bool = False
    abandonment_timeout_minutes: float = Field(default=30.0, gt=0.0)
    completion: Completion
    recruitment: Recruitment = Recruitment()
    consent: ConsentPage
    screening: list[ScreeningQuestion] = Field(min_length=1)
    instructions: list[Page] = Field(min_length=1)
    example_walk: ExampleClip
    example_bad: ExampleClip
    pairs: list[StimulusPair] = Field(min_length=1, max_length=1)
    groups: list[OrderGroup] = Field(min_length=2, max_length=2)
    items: list[Item] = Field(min_length=1)
    sequence_intro: list[str] = Field(
        default_factory=lambda: ["Watch the animation once from start to finish."]
    )

    @model_validator(mode="after")
    def _consistent(self) -> Self:
        if sorted(g.number for g in self.groups) != [1, 2]:
            raise ValueError("groups must be numbered 1 and 2, once each")
        if {g.order for g in self.groups} != {"original_first", "optimized_first"}:
            raise ValueError(
                "groups must cover both orders: one 'original_first', one 'optimized_first'"
            )
        for name, ids in (
            ("items", [i.id for i in self.items]),
            ("screening", [q.id for q in self.screening]),
        ):
            dupes = sorted({x for x in ids if ids.count(x) > 1})
            if dupes:
                raise ValueError(f"{name} ids must be unique; repeated: {dupes}")
        if not self.rating_items or not self.comparison_items:
            raise ValueError("items need at least one 'rating' and one 'comparison' item")
        return self

    @property
    def rating_items(self) -> list[Item]:
        return [i for i in self.items if i.kind == "rating"]

    @property
    def comparison_items(self) -> list[Item]:
        return [i for i in self.items if i.kind == "comparison"]

    @property
    def pair(self) -> StimulusPair:
        return self.pairs[0]

    def order_of(self, group: int) -> Order:
        """The presentation order of ``group``."""
        for g in self.groups:
            if g.number == group:
                return g.order
        raise ValueError(f"group {group} is not defined; expected 1 or 2")

    def sha256(self) -> str:
        """A stable digest of the validated definition."""
        blob = json.dumps(self.model_dump(mode="json"), sort_keys=True).encode()
        return hashlib.sha256(blob).hexdigest()


def _format(exc: ValidationError, source: str) -> str:
    lines = [f"{source}: invalid study file ({exc.error_count()} problem(s))"]
    for err in exc.errors():
        field = ".".join(str(p) for p in err["loc"]) or "(top level)"
        lines.append(f"  {field}: {err['msg']}")
    return "\n".join(lines)


def parse_study(data: dict[str, Any], *, source: str = "<study>") -> StudyConfig:
    """Validate an already-parsed study mapping."""
    try:
        return StudyConfig.model_validate(data)
    except ValidationError as exc:
        raise StudyFileError(_format(exc, source)) from exc


def load_study(path: Path) -> StudyConfig:
    """Read and validate the TOML study file at ``path``."""
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError as exc:
        raise StudyFileError(f"{path}: study file not found") from exc
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise StudyFileError(f"{path}: not valid TOML: {exc}") from exc
    return parse_study(data, source=str(path))
