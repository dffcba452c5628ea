"""Tests of hapc_drake.body."""
