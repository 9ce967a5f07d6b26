"""Protocol and rig files: schemas, loading with file:line errors, finger sets, design expansion."""
