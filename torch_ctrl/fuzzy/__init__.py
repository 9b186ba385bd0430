"""Neuro-fuzzy learning controllers: the original lateral controllers of the docking experiment
(thesis 7.1), reconstructed as fuzzy n-step Q-learning (Glorennec, Jouffe) started as a PD law."""
