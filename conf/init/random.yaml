# Value output weights uniform in [-scale, scale], per learner (the thesis's docking start, 7.2).
kind: random
scale: 1.0
