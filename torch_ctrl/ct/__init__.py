"""Continuous-time reinforcement learning (thesis chapter 3)."""
