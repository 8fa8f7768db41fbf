"""Pictures of results: the paper's figures (matplotlib), offscreen videos (MuJoCo, EGL:
the view, the renderer, the overlay, frames in processes, the encoder) and a sweep's
figures. It draws saved trajectories, whatever ran them.

Imports ``errors``, ``ts``, ``plants`` and ``output``; never ``scenario``, ``loop``,
``onboard``, ``studies`` or ``cli`` (tests/test_layers.py checks it).
"""
