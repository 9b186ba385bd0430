# Value weights start as the approximator's init (NRBF: zero, thesis section 5.1).
kind: zero
