"""Run folders, manifests and tidy tables (not yet built)."""
