"""Scenario campaigns: thousands of encounters through the real loop, scored from ground truth.

The one package besides tests/ and bench/ that imports both ``service`` and ``sim``: it sits above
them.  ``sources`` (canonical, seeded random, DNV trafficgen) -> ``lockstep`` (the real service and
plant on one virtual clock) or full mode (the two processes over loopback, as ``make demo``) ->
``truth`` (ground truth) -> ``score`` (the evaluator) -> ``aggregate`` (figures, goals) -> ``report``.
See docs/campaign.md.
"""
