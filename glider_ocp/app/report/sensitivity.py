"""Report section of the sensitivity layer."""

from __future__ import annotations

from .context import ReportContext


def section(ctx: ReportContext) -> str:
    """The sensitivity section of the report."""
    from ...sensitivity import report_section

    return report_section(ctx)
