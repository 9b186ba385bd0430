# monitor=som: every `every` trials fit a SOM to one learner's visited states [x; V(x)] (eq. 4.13)
# and log its projection (figures/som_monitor), the reference vectors (embedding projector) and
# som/* scalars (thesis section 4.3-4.4; docs/som.md).
defaults:
  - /som@map: batch
kind: som
rows: 6               # lattice of the map
cols: 8
every: 5              # trials between fits
learner: 0            # which learner of the population is watched
include_value: true   # fit [x; V(x)] (eq. 4.13) instead of x
max_samples: 2000     # at most this many visited states per fit (evenly subsampled)
