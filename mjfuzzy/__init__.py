"""mjfuzzy: a MuJoCo-backed validation harness for indirect adaptive T-S fuzzy control.

The paper's method (Takagi-Sugeno model, normalized gradient estimator, per-rule pole
placement, PDC law, stability monitor) on the paper's analytic plants and on MJCF plants
simulated by MuJoCo.
"""

__version__ = "0.1.0"
