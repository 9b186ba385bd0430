tensorboard: true       # write TensorBoard events into <run dir>/tb
figures: true           # draw figures (TensorBoard images and <run dir>/figures/*.png)
checkpoint_every: 10    # trials between checkpoints (0: only at the end)
progress_every: 1       # trials between progress lines on stdout (0: quiet)
