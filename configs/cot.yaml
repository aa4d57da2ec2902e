# Table 2: passive Chain-of-Thought against dialogue, for the NavGPT and MapGPT styles (base and + CoT without
# dialogue; + T2E is the deviation condition of configs/paper_grid.yaml, which `t2e report` reads beside these).
# t2e eval --out campaigns/cot --data val_unseen --faults field --grid configs/cot.yaml --workers 2
navigation.agent: [navgpt, mapgpt]
navigation.reasoning: [cot]
dialogue.trigger: [none]
