"""The participant flow as data: the ordered steps and what follows each one."""

from __future__ import annotations

from enum import StrEnum


class Step(StrEnum):
    """One page of the participant flow (the value is the URL segment)."""

    consent = "consent"
    screening = "screening"
    instructions = "instructions"
    example_walk = "example_walk"
    example_bad = "example_bad"
    clip_1 = "clip_1"
    questionnaire_1 = "questionnaire_1"
    clip_2 = "clip_2"
    questionnaire_2 = "questionnaire_2"
    comparison = "comparison"
    done = "done"
    excluded = "excluded"


FLOW: tuple[Step, ...] = (
    Step.consent,
    Step.screening,
    Step.instructions,
    Step.example_walk,
    Step.example_bad,
    Step.clip_1,
    Step.questionnaire_1,
    Step.clip_2,
    Step.questionnaire_2,
    Step.comparison,
    Step.done,
)
TERMINAL: frozenset[Step] = frozenset({Step.done, Step.excluded})
CLIP_STEPS: frozenset[Step] = frozenset(
    {Step.example_walk, Step.example_bad, Step.clip_1, Step.clip_2}
)
QUESTION_STEPS: frozenset[Step] = frozenset(
    {Step.questionnaire_1, Step.questionnaire_2, Step.comparison}
)
# Which sequence position (1 or 2) a clip or questionnaire step refers to.
POSITION: dict[Step, int] = {
    Step.clip_1: 1,
    Step.questionnaire_1: 1,
    Step.clip_2: 2,
    Step.questionnaire_2: 2,
}


def next_step(step: Step, *, excluded: bool = False) -> Step:
    """The step after ``step``; exclusion at screening ends the flow at ``excluded``."""
    if step in TERMINAL:
        raise ValueError(f"step {step.value!r} is terminal; nothing follows it")
    if excluded:
        if step is not Step.screening:
            raise ValueError(f"only screening can exclude, not step {step.value!r}")
        return Step.excluded
    return FLOW[FLOW.index(step) + 1]


def has_reached(current: Step, step: Step) -> bool:
    """Whether a participant at ``current`` has reached (or passed) ``step``."""
    if current is Step.excluded:
        return step in (Step.consent, Step.screening, Step.excluded)
    if step is Step.excluded:
        return False
    return FLOW.index(current) >= FLOW.index(step)


def parse_step(value: str) -> Step | None:
    """The step named ``value``, or ``None`` when there is no such step."""
    try:
        return Step(value)
    except ValueError:
        return None


def clip_name(step: Step, order: str) -> str:
    """The stimulus name shown at a clip step for a presentation order."""
    if step is Step.example_walk or step is Step.example_bad:
        return step.value
    first, second = (
        ("original", "optimized") if order == "original_first" else ("optimized", "original")
    )
    return first if POSITION[step] == 1 else second
