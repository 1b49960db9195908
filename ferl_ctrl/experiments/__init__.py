"""Experiments: one module per result; each returns data and writes figures/JSON."""
