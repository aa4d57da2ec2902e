"""Talk2Escape proactive dialogue: triggers, translator, oracle hints, assistance block, human channel.

Pure parts only; nothing here imports the simulator (goal distances, shortest paths and views are
handed in by the episode runner). See docs/dialogue.md.
"""
