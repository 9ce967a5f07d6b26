"""Composition: procedures per experiment kind, the run loop, the journal and resume."""
