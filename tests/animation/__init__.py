"""Tests of hapc_drake.animation."""
