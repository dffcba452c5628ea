"""Bundled sweep files (YAML)."""
