"""Reports from run folders: the paper's Table 1 and Figures 4-5, statistics over seeds, comparisons.

Imports point one way: ``runs`` (the data model: ``Run``, ``Scores``) and ``statistics`` know no other
module; ``tables``, ``figures``, ``failures`` and ``variants`` read runs and compute; ``summary`` joins
published run sets; ``report`` only renders and writes.
"""
