"""Tests of hapc_drake.model_import."""
