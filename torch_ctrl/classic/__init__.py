"""Classic controllers: the PD law of the docking loops (thesis 6.5, 7.1)."""
