"""One Drake LeafSystem per agent (controller side and simulated-subject side)."""
