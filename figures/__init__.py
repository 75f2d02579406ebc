"""The paper's figures in Altair from warehouse queries, a scenario viewer, and one offline report."""

from __future__ import annotations

from figures.pipeline import build_all_figures

__all__ = ["build_all_figures"]
