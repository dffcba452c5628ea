"""Tests of hapc_drake.config."""
