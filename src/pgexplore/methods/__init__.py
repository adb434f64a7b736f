"""The methods, by family: ``pg`` (Algorithms 1 and 2, pg-bonus), ``explore`` (Algorithm 5,
MaxEnt, PC-PG) and ``value`` (the value-based baselines and optimistic NPG). Each family owns
its options, presets, schedule and kernels; the engine (``pgexplore.engine``) runs any of them
through the method protocol and names them only in its registry (``engine.registry``)."""
