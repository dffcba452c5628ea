"""Tests of hapc_drake.laws."""
