"""ATV-ISS docking simulator (thesis chapters 6-7): a documented reconstruction
(docs/docking.md).

``params`` (numbers and compose-time checks), ``dynamics`` (Clohessy-Wiltshire translation and
small-angle attitude, exact discretisation), ``disturbance`` (the ISS port saw-tooth as a 10-term
Fourier series), ``geometry`` (R-transform, guidance point, port-to-port error), ``navigation``
(noisy rendezvous sensor and alpha-beta velocity estimation), ``rewards`` (thesis 7.4-7.6),
``simulator`` (rates, thrust limits, bounds, 400 s trials, per-learner auto-reset).
"""
