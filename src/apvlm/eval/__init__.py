"""Evaluation: the paper's metrics, its experiment protocols, sweeps and reports."""
