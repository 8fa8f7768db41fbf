"""What an experiment is: the :class:`~mjfuzzy.scenario.record.Scenario` record, the
scenario-file reader and its key table, the files' format version, the registry of named
scenarios and the plants that run them, bring-your-own MJCF, the nominal model apart from
the true plant, the settle band, the controller a scenario names (and the consent that a
user's code needs), the LQR's default weights and the checks of single values.

Nothing here runs a closed loop. Imports ``errors``, ``ts``, ``plants`` and ``output``
(for the safe names of output folders); never ``loop``, ``onboard``, ``viz``, ``studies``
or ``cli`` (tests/test_layers.py checks it).
"""
