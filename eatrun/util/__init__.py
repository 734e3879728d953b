"""Utilities every layer may use: name registries with suggestions (:mod:`~eatrun.util.registry`),
the scalar/array namespaces of the model code (:mod:`~eatrun.util.xp`), the strict pydantic
base of every configuration section (:mod:`~eatrun.util.strict`) and the lazy names of packages
(:mod:`~eatrun.util.lazy`).
"""
