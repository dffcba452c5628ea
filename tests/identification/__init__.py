"""Tests of hapc_drake.identification."""
