"""Tabular reinforcement learning (thesis chapter 2): finite MDPs as tensors, dynamic programming
(``dp``), epsilon-greedy (``policy``), TD(lambda), Watkins' Q(lambda), Sarsa(lambda) and Peng's
Q(lambda) (``learners``), and populations of learners in lockstep (``episodes``)."""
