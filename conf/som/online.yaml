# The online rule (thesis eq. 4.3): one sample at a time in random order, alpha and sigma decreasing.
defaults:
  - batch
  - _self_

rule: online
epochs: 10
