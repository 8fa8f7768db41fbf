"""Studies built on the loop: analytic vs MuJoCo comparison, the paper's reproduction and
its claims report, ``beyond`` and ``robots``, the findings, and model-mismatch sweeps
(``sweep/``).

Imports every room below it (``errors``, ``ts``, ``plants``, ``output``, ``scenario``,
``loop``, ``onboard``, ``viz``); never ``cli`` (tests/test_layers.py checks it).
"""
