"""Tasks: one per file, each batched over environments."""
