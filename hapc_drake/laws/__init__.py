"""Pure functions for the controller and muscle math; no Drake here."""
