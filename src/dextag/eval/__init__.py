"""Evaluation: completion metric, experiment runners (ablation, splits, scaling), tables, plots, videos."""
