"""An example user controller: one state feedback placed on the nominal model.

Run it as any built-in controller::

    mjfuzzy run pendulum --controller python:mjfuzzy.examples.nominal_placement:NominalPlacement

or name a file of your own: ``--controller python:path/to/my_controller.py:MyController``.
A controller is any class with ``reset(context)`` and ``act(k, episodes, y) -> u`` (the
protocol :class:`mjfuzzy.Controller`); its constructor takes no
arguments. It acts on every running episode of a batch at once; ``episodes`` are the
episode indices of the rows of ``y``, so per-episode state is indexed by them (an episode
that diverged is no longer among them). The loop clips the returned command to the input
limits (``context.u_lo``, ``context.u_hi``) and saves both (``u_cmd`` and ``u``).

This one: ``u = -K x`` with K from python-control's ``place`` on the nominal model at
the origin (``context.A_origin``, ``context.B_origin``), the poles of the scenario's
first rule; a non-adaptive, non-fuzzy baseline. It also counts the steps it acted on per
episode (``steps``), to show where per-episode state belongs.
"""

from __future__ import annotations

import numpy as np

__all__ = ["NominalPlacement"]


class NominalPlacement:
    """u = -K x, K placed once per episode on the nominal model linearized at the origin."""

    def reset(self, context) -> None:
        import control  # deferred: python-control: ~0.4 s to import, only for this reference

        poles = np.asarray(context.poles[0], complex)
        self.K = np.stack([np.atleast_2d(control.place(A, B, poles))
                           for A, B in zip(context.A_origin, context.B_origin, strict=True)])
        self.steps = np.zeros(context.n_episodes, int)

    def act(self, k: int, episodes: np.ndarray, y: np.ndarray) -> np.ndarray:
        self.steps[episodes] += 1
        return -np.einsum("emn,en->em", self.K[episodes], y)

    def describe(self) -> dict:
        return {"K": self.K.tolist(), "placed_with": "control.place on the nominal model at "
                "the origin, the first rule's poles"}
