# The periodic-k study: how often to intervene. The periodic trigger asks every k steps; the paper finds SR rising
# with frequency for a weak agent and an inverted U for a strong one (GTA best at k = 5). `t2e report` draws SR
# against k, one line per agent (fig_periodic_k.png), from the grid folder.
# t2e eval --out campaigns/periodic_k --data val_unseen --faults field --grid configs/periodic_k.yaml --workers 2
navigation.agent: [navgpt, gta]
dialogue.trigger: [periodic]
dialogue.periodic_every: [1, 3, 5, 7, 10]
