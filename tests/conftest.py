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


ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture
def regenerate(tmp_path):
    """``regenerate(command, page, perturbed=False) -> (fresh, committed, DIR)``: run
    ``mjfuzzy COMMAND --out DIR`` on the pinned floating-point path (as ``--update-docs``
    does) and return the page it wrote (``DIR/PAGE``), the committed ``docs/PAGE`` and DIR;
    with
    ``perturbed``, the arm's initial estimates move by one ulp (tests/perturbed_run.py)."""
    import subprocess
    import sys

    from mjfuzzy.studies.numerics import pinned_env

    def run(command, page, perturbed=False):
        out = tmp_path / f"{command}-{'ulp' if perturbed else 'plain'}"
        head = ([str(ROOT / "tests" / "perturbed_run.py")] if perturbed
                else ["-m", "mjfuzzy.cli"])
        r = subprocess.run([sys.executable, *head, command, "--out", str(out)],
                           capture_output=True, text=True, timeout=900, env=pinned_env(),
                           cwd=ROOT)
        assert r.returncode == 0, r.stderr
        return (out / page).read_text(), (ROOT / "docs" / page).read_text(), out

    return run


def assert_same_page(fresh: str, committed: str, page: str, command: str) -> None:
    """Fail with what moved (:func:`mjfuzzy.studies.pages.page_differences`) where the fresh
    page says otherwise than the committed one beyond the tolerances the pages state."""
    from mjfuzzy.studies.pages import page_differences, stale_page_message

    diffs = page_differences(fresh, committed)
    assert not diffs, stale_page_message(page, command, diffs, fresh, committed)
