"""Report section of the calibration layer."""

from __future__ import annotations

from .context import ReportContext


def section(ctx: ReportContext) -> str:
    """The calibration section of the report."""
    from ...calibration import report_section

    return report_section(ctx)
