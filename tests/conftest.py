import os
import tempfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, settings
from hypothesis.configuration import set_hypothesis_home_dir

import mjfuzzy  # noqa: F401 - sets MUJOCO_GL=egl before any test module imports mujoco

# Hypothesis keeps a cache (and, off CI, its example database) under .hypothesis/ in the
# working directory; kept outside the checkout so the suite leaves the tree as it found it.
set_hypothesis_home_dir(Path(tempfile.gettempdir()) / "mjfuzzy-hypothesis")

# Property-based tests: a small, derandomized example count in CI (the same examples every
# run, no database written into the tree); HYPOTHESIS_PROFILE=thorough for a long search.
settings.register_profile("ci", max_examples=25, deadline=None, derandomize=True,
                          database=None, print_blob=True,
                          suppress_health_check=[HealthCheck.too_slow,
                                                 HealthCheck.data_too_large])
settings.register_profile("thorough", max_examples=300, deadline=None, print_blob=True,
                          suppress_health_check=[HealthCheck.too_slow,
                                                 HealthCheck.data_too_large])
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))


@pytest.fixture
def rng():
    return np.random.default_rng(12345)
