tensorboard: false
figures: false
checkpoint_every: 0
progress_every: 0
