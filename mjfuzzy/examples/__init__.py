"""Examples of user code that mjfuzzy runs: a controller of your own
(``--controller python:mjfuzzy.examples.nominal_placement:NominalPlacement``)."""
