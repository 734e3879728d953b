"""Tables and figures, as functions of run folders or sweep rows: the figures of a run or a
comparison (:mod:`~eatrun.report.plots`), ``report.md`` and the comparison tables
(:mod:`~eatrun.report.tables`), and a sweep's tables and figures (:mod:`~eatrun.report.sweep`).
"""
