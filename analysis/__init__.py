"""Statistical analysis of transition-study responses (SPEC §3, §4, §6).

Library only: no settings, no printing; never imports ``app`` or ``stimuli``.

>>> import analysis
>>> responses = analysis.simulate_responses(26, seed=1)
>>> result = analysis.analyze(responses)
>>> sorted(result.mixed)[:2]
['natural', 'noticeable']
"""

from analysis.anova import ANOVA_COLUMNS, MIXED_COLUMNS, anova
from analysis.descriptives import Descriptives, descriptives
from analysis.diagnostics import Diagnostics, diagnostics
from analysis.effects import PairedEffect, paired_effect, partial_eta_squared_ci
from analysis.errors import AnalysisError, DesignError, NoResponsesError, SchemaError
from analysis.multiplicity import holm
from analysis.nonparametric import (
    TestResult,
    art_anova,
    brunner_munzel,
    mann_whitney,
    sign_flip_test,
    wilcoxon_signed_rank,
)
from analysis.power import detectable_effect, power, power_curve, required_n, sensitivity_table
from analysis.report import ReportFiles, main_tables_text, render_report, report_data
from analysis.schema import COLUMNS, load_responses, validate_responses
from analysis.simulate import simulate_responses
from analysis.study import (
    PAPER_PUBLISHED,
    ItemAnova,
    StudyAnalysis,
    analyze,
    between_anova,
    mixed_anova,
    paper_anova,
    paper_f_check,
)

__all__ = [
    "ANOVA_COLUMNS",
    "COLUMNS",
    "MIXED_COLUMNS",
    "PAPER_PUBLISHED",
    "AnalysisError",
    "Descriptives",
    "DesignError",
    "Diagnostics",
    "ItemAnova",
    "NoResponsesError",
    "PairedEffect",
    "ReportFiles",
    "SchemaError",
    "StudyAnalysis",
    "TestResult",
    "analyze",
    "anova",
    "art_anova",
    "between_anova",
    "brunner_munzel",
    "descriptives",
    "detectable_effect",
    "diagnostics",
    "holm",
    "load_responses",
    "main_tables_text",
    "mann_whitney",
    "mixed_anova",
    "paired_effect",
    "paper_anova",
    "paper_f_check",
    "partial_eta_squared_ci",
    "power",
    "power_curve",
    "render_report",
    "report_data",
    "required_n",
    "sensitivity_table",
    "sign_flip_test",
    "simulate_responses",
    "validate_responses",
    "wilcoxon_signed_rank",
]
