"""Files and caches: the one place larynx-sim reads the user's files and writes its own.

- atomic_files: files and folders that appear whole or not at all (`atomic_write_text`,
  `staged_folder`, output-folder checks);
- input_files: reading an input file (`read_text`, `parse_toml`) with one-line errors;
- csv_table: the small CSV tables of the bench and phantom experiments (mm, deg);
- cache: `cache_dir()`, ~/.cache/larynx-sim or $LARYNX_SIM_CACHE;
- checked_npz: cache entries that carry their own checksum;
- provenance: what ran a result (`versions`, `machine_description`).

Imports only the foundation modules of `models` (errors).
"""
