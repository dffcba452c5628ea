"""Tests of hapc_drake.rig."""
