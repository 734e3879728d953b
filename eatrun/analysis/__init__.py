"""Numbers computed from results: the run metrics (:mod:`~eatrun.analysis.metrics`) and the
paper's claims C1-C13 with their verdict rules (:mod:`~eatrun.analysis.claims`).
"""
