"""Onboarding a robot: ``mjfuzzy check``'s judging of a scenario without simulating it
(preflight: timing, ranges, local models, equilibria, failures a run could miss, physics
the local models leave out) and ``mjfuzzy init``'s drafting of a scenario file for any MJCF
model (its failure bounds, poles and rules).

Above the loop, since judging a first command or drafting poles uses it. Imports
``errors``, ``ts``, ``plants``, ``output``, ``scenario`` and ``loop``; never ``viz``,
``studies`` or ``cli`` (tests/test_layers.py checks it).
"""
