"""The models: what a closed loop is made of, with no solver and no I/O.

- :mod:`~eatrun.model.plants`: one file per plant with its controllers and defaults, and the
  registry ``PLANTS``; :mod:`~eatrun.model.base` the plant and controller interfaces;
- :mod:`~eatrun.model.paths`: the path library and ``PATHS``;
- :mod:`~eatrun.model.tracking`: the rate laws sigma(g, r, t) (TT, NDEAT, SDEAT, PF) and ``METHODS``;
- :mod:`~eatrun.model.perturbations`: the wrappers between demanded inputs and the plant;
- :mod:`~eatrun.model.system`: the closed loop y = (q, w, r) and every signal of it.
"""
