"""Sim versus real: align a touchdown recording with its simulation, locate the mismatch, name
the missing physics from a library of candidate terms, fit it, report (docs/diagnose.md).

Modules: profiles (recording profiles), recording (bags), csv_import, simchannels (predictions),
align, locate, plugins (term API), candidates (the hypotheses), truth (the corpus' hidden
effects, kept apart), corpus, fitting (Diagnoser), sparse (STLSQ proposal), report, benchmark.
"""
from __future__ import annotations
