"""Report section of the codegen layer."""

from __future__ import annotations

from .context import ReportContext


def section(ctx: ReportContext) -> str:
    """The codegen section of the report."""
    from ...codegen import report_section

    return report_section(ctx)
