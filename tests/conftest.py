"""Settings for the whole test run."""
import os

# The JAX tests run the batched controller on the CPU for a second or two of simulated time, where XLA's
# optimising compile is much of their cost: at its lowest optimisation level three of them took 134 s instead of
# 186 s (measured). The operations are the same; fusion differs, so float32 rounding may, well inside the tests'
# tolerances. A flag set by whoever runs the tests wins.
os.environ.setdefault("XLA_FLAGS", "--xla_backend_optimization_level=0")
