"""hapc-drake: the hybrid adaptive path controller (HAPC) for patient–exoskeleton–FES gait
rehabilitation, as Drake diagrams that run in simulation and on the rig.

For studies in Python: `hapc_drake.run(scenario, ...)`, `hapc_drake.compare(...)` and
`hapc_drake.sweep(...)` (see `hapc_drake.api`); a bad input raises `hapc_drake.ConfigError`
with the command line's message."""

__version__ = "0.1.0"
__all__ = ["ConfigError", "Comparison", "Run", "Sweep", "compare", "load", "run", "sweep"]


def __getattr__(name: str):
    """The API's names, imported on first use (the command line starts without Drake)."""
    if name in __all__:
        from hapc_drake import api

        return getattr(api, name)
    raise AttributeError(f"module 'hapc_drake' has no attribute {name!r}")
