"""Algorithm 5 (policy gradient with exploration) and the methods that are Algorithm 5 with
another inner reward: ``explore`` (``method.py``), ``maxent`` and ``pcpg``. The family holds
its options (``config.py``, on Algorithm 1's), presets, schedule, variants (``pieces.py``),
episode and records. Importing the package imports no JAX (the options are read first)."""
