"""The closed loop: scenarios, the simulator of the paper's Fig. 1, results, and plants
built from your own MJCF. Imports ``ts`` and ``plants``, never ``viz`` or ``studies``."""
