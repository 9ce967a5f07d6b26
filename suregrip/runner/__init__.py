"""Composition: procedures per experiment kind, the run loop, journal and resume (not yet built)."""
