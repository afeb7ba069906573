"""Whole-flight safety: where each aircraft can be in every phase, and one separation check over it."""
