"""Sim-to-real validation: measure where the simulator and a robot disagree, identify the robot from its own
logs, and write the calibrated configuration that closes the gap (docs/validation.md).

- :mod:`.excitation`: the excitation plans (joint targets as a pure function of time) and their safety check;
- :mod:`.collect`: drive a plan on a robot (over DDS, or the simulated Go2 in-process) and log it;
- :mod:`.log`: a run's low-level log as arrays (:class:`~.log.RobotLog`);
- :mod:`.replay`: the logged commands replayed in windows on the MuJoCo model (set up once, run often);
- :mod:`.identify`: the fit on ``mujoco.sysid`` (parameter space, residual, optimiser, intervals, outputs);
- :mod:`.validate`: open- and closed-loop comparison of a run with the simulator (``t2e validate``);
- :mod:`.campaign`: episodes deployed against a reality and re-simulated (``t2e validate --campaign``);
- :mod:`.report`: the HTML pages.
"""
