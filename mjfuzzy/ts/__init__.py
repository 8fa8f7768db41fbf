"""The paper's controller, pure numpy: membership functions and the T-S rule base
(eqs. 2-5), the normalized gradient estimator (eqs. 11-15), per-rule pole placement
(eq. 7), the PDC law (eq. 8) and the stability monitor (eqs. 10, 16-25).

Imports ``errors`` only: neither MuJoCo nor the plants nor any room above
(tests/test_layers.py checks it).
"""
