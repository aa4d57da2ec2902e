"""The Talk2Escape loop and its two wirings: a simulated episode and a robot deployment, with the recorder.

- :mod:`.loop`: the method itself (views, monitor, question, hint, prompt, waypoint, tracking), once;
- :mod:`.episode`: the simulator's wiring (world, ground truth, oracle, metrics): ``t2e run``;
- :mod:`.deploy` and :mod:`.deploy_controller`: the robot's wiring over DDS, no ground truth: ``t2e deploy``;
- :mod:`.recorder`: the run folder (transcript, MCAP, views, map, metrics) both wirings write.
"""
