"""Settings for the whole test run."""
import os

# The JAX tests run the batched controller on the CPU for a second or two of simulated time, where XLA's
# optimising compile is most of their cost: its lowest optimisation level compiles in about half the time,
# with the same arithmetic (only fusion and scheduling differ). A flag set by whoever runs the tests wins.
os.environ.setdefault("XLA_FLAGS", "--xla_backend_optimization_level=0")
