"""Tests of hapc_drake.cli."""
