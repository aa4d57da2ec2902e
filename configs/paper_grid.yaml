# The paper's Table 1 / Table 3 grid: the three agents, no dialogue and the four automatic triggers, with the paper's
# straight-line oracle and the geodesic variant. The no-dialogue condition runs once per agent: the oracle is never
# asked there and a run is deterministic, so `t2e report` pairs that one campaign with both oracles' groups.
# t2e eval --out campaigns/paper --data val_unseen --faults field --grid configs/paper_grid.yaml --workers 2
# (the RxR-CE-like table: the same with --data rxr_val_unseen --out campaigns/paper_rxr)
navigation.agent: [navgpt, mapgpt, gta]
dialogue.oracle: [euclidean, geodesic]
dialogue.trigger: [none, repeat, deviation, hybrid, periodic]
