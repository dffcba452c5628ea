"""Tests of hapc_drake.comparison."""
