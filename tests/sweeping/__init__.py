"""Tests of hapc_drake.sweeping."""
