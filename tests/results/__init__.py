"""Tests of hapc_drake.results."""
