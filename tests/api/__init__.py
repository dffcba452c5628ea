"""Tests of the Python API (hapc_drake.api: `run`, `compare`, `sweep`)."""
