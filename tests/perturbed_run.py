"""``python tests/perturbed_run.py COMMAND ...``: an mjfuzzy command with the arm's initial
estimates A0, B0 moved by one ulp (numpy.nextafter, every entry upward), for the tests that
check that a published page holds only what a last-bit change leaves alone."""

import sys

import numpy as np

import mjfuzzy.scenario.registry as scenarios

_load = scenarios.load_scenario_file


def _one_ulp(path, layout=None):
    sc = _load(path, layout)
    if sc.name == "arm" and sc.A0 is not None:
        sc = sc.replace(A0=np.nextafter(sc.A0, np.inf), B0=np.nextafter(sc.B0, np.inf))
    return sc


scenarios.load_scenario_file = _one_ulp

from mjfuzzy.cli.entry import main  # noqa: E402 - after the patch, like any later import

sys.exit(main(sys.argv[1:]))
