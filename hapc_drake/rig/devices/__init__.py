"""Device clients: one per device, speaking its codec over a transport; no Drake."""
