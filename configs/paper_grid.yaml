# The paper's Table 1 / Table 3 grid: both agents, no dialogue and the four automatic triggers.
# t2e eval --out campaigns/paper --data val_unseen --faults field --grid configs/paper_grid.yaml --workers 2
navigation.agent: [navgpt, mapgpt]
dialogue.trigger: [none, repeat, deviation, hybrid, periodic]
