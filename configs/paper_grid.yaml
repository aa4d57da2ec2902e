# The paper's Table 1 / Table 3 grid: both agents, no dialogue and the four automatic triggers, with the paper's
# straight-line oracle and the geodesic variant (the no-dialogue condition runs once per oracle: the oracle is
# never asked there, so the pair measures how much two runs of the same episode differ).
# t2e eval --out campaigns/paper --data val_unseen --faults field --grid configs/paper_grid.yaml --workers 2
navigation.agent: [navgpt, mapgpt]
dialogue.oracle: [euclidean, geodesic]
dialogue.trigger: [none, repeat, deviation, hybrid, periodic]
