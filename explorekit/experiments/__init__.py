"""Experiment tooling: result files, MLflow tracking, sweep jobs and progress, sync, reports and comparisons."""
