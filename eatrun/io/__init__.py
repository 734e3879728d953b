"""Files: atomic writes and run folders (:mod:`~eatrun.io.output`), the CSV columns
(:mod:`~eatrun.io.timeseries`), ``log.mcap`` (:mod:`~eatrun.io.mcap`), a run tied to its folder
(:mod:`~eatrun.io.runs`) and run folders read back (:mod:`~eatrun.io.rundata`).
"""
