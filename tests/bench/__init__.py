"""Tests of hapc_drake.bench."""
