"""``mjfuzzy margin``: each controller's breaking point along one axis (how much mismatch
it takes before its settled fraction's Wilson 95% lower bound drops below a target),
found by bracketing and bisection on batched episodes, with the linear closed loop's
eigenvalue prediction beside it for the fixed gains and LQR.

Imports ``errors``, ``loop``, ``scenario``, ``output`` and ``studies.sweep`` (a margin's
evaluations are sweep cells); never ``cli``.
"""
