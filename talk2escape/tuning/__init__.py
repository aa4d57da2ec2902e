"""Controller tuning (``t2e tune``): a resumable study over locomotion and tracker parameters scored on
scenarios, on the CPU controller or batched on MJX, and its report.

- :mod:`.study`: the search space, the study's specification and its storage;
- :mod:`.search`: running a study (CPU workers, or the MJX backend of :mod:`.mjx_backend`), the best set;
- :mod:`.scenarios` and :mod:`.testbed`: the scored scenarios and the simulated test stand they run on;
- :mod:`.mjx_rollout` and :mod:`.mjx_population`: batched Go2 rollouts with the JAX controller;
- :mod:`.report`: held-out re-scoring and the study's plots.
"""
