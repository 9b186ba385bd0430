# The system's own f(x, u); df/du by autograd through it (docs/architecture.md#gradients-by-autograd).
kind: known
