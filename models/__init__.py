"""Bundled model data: SDFormat leg + exoskeleton, muscle geometry, reference path, subjects."""
