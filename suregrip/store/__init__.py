"""Run folders: manifests, fsynced journals, tidy tables; writing (run_folder) and reading (reading)."""
