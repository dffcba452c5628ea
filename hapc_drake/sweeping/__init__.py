"""Parameter sweeps: many scenario cases expanded from one sweep file (`hapc sweep`)."""
