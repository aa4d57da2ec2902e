# The paper's Table 1 / Table 3 grid: both agents, no dialogue and the four automatic triggers, with the paper's
# straight-line oracle and the geodesic variant. The no-dialogue condition runs once per agent: the oracle is never
# asked there and a run is deterministic, so `t2e report` pairs that one campaign with both oracles' groups.
# t2e eval --out campaigns/paper --data val_unseen --faults field --grid configs/paper_grid.yaml --workers 2
navigation.agent: [navgpt, mapgpt]
dialogue.oracle: [euclidean, geodesic]
dialogue.trigger: [none, repeat, deviation, hybrid, periodic]
