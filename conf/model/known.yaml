# The system's own f(x, u); df/du by autograd through it (DESIGN 2.2).
kind: known
