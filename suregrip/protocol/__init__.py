"""Protocol files: schema, loading with file:line errors, design expansion (not yet built)."""
