"""Campaigns and reports: many episodes into one resumable folder (``t2e eval``), and the paper's tables
from it (``t2e report``).

- :mod:`.evaluate`: the episodes of a split or a grid of conditions, serial, in worker processes or on Ray;
- :mod:`.report`: Table 1 / Table 3 style tables, confidence intervals and figures from a campaign folder.
"""
