"""Tests of hapc_drake.agents."""
