"""Tables I-IV, sample evaluation, grip-state summary and threshold derivation (pure: DataFrames in, values out)."""
