"""The commands above the library: ``compare`` (:mod:`~eatrun.commands.compare`), ``reproduce``
(:mod:`~eatrun.commands.reproduce`), ``list`` (:mod:`~eatrun.commands.catalog`) and the signal
handling of the CLI (:mod:`~eatrun.commands.interrupt`). :mod:`eatrun.cli` parses and delegates.
"""
