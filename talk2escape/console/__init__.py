"""The web console: a supervisor watches a run live, answers the robot's questions, halts it, and looks back
over a finished run folder (``t2e console``, ``--human web``). See :mod:`.server`."""
