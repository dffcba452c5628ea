"""Tests of hapc_drake.sim."""
