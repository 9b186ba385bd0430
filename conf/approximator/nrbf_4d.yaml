# NRBF on a 9^4 grid: the value over a 4-D state (the MIMO learner's (e_y, de_y, e_z, de_z), or
# the per-axis 4-D input of eq. 7.1); otherwise as approximator=nrbf.
defaults:
  - nrbf
  - _self_

counts: [9, 9, 9, 9]  # centres per state dimension (6,561 per learner)
