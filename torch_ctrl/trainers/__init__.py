"""Trial loops: run a population of learners through trials, with callbacks."""
