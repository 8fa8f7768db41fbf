"""The closed loop of the paper's Fig. 1: the lock-step engines (the numpy reference, the
compiled and fused engines, the lanes), the controllers and their protocol, the stability
monitor, the loop's arrays and the results (:class:`~mjfuzzy.loop.results.Trajectory`)
with their files.

A scenario goes in, a trajectory comes out. Imports ``errors``, ``ts``, ``plants``,
``output`` and ``scenario``; never ``onboard``, ``viz``, ``studies`` or ``cli``
(tests/test_layers.py checks it).
"""
