"""Tables I-IV, sample evaluation, grip-state summary, threshold derivation (not yet built)."""
