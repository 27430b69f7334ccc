"""Statistical analysis of transition-study responses (SPEC §3, §4, §6)."""

from analysis.anova import anova
from analysis.errors import AnalysisError, DesignError, SchemaError
from analysis.schema import load_responses, validate_responses
from analysis.simulate import simulate_responses

__all__ = [
    "AnalysisError",
    "DesignError",
    "SchemaError",
    "anova",
    "load_responses",
    "simulate_responses",
    "validate_responses",
]
