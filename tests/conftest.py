import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))


@pytest.fixture
def registries():
    """Restore every registry (plants and their controllers, paths, methods, perturbation types),
    the record of loaded plugins and of what each registered (eatrun.model.provenance) after the test."""
    from eatrun.model import plugins as P
    from eatrun.model import provenance as R
    from eatrun.model.paths import PATHS
    from eatrun.model.perturbations import PERTURBATIONS
    from eatrun.model.plants import PLANTS
    from eatrun.model.tracking import METHODS

    saved = [(reg, dict(reg._entries), dict(reg._docs)) for reg in (PLANTS, PATHS, METHODS, PERTURBATIONS)]
    controllers = {n: dict(PLANTS.get(n).controllers) for n in PLANTS}
    loaded, ep = list(P._LOADED), list(P._ENTRY_POINTS_LOADED)
    records, providers = dict(R._RECORDS), dict(R._PROVIDERS)
    modules = set(sys.modules)
    yield
    for reg, entries, docs in saved:
        reg._entries.clear()
        reg._entries.update(entries)
        reg._docs.clear()
        reg._docs.update(docs)
    for n, c in controllers.items():
        PLANTS.get(n).controllers.clear()
        PLANTS.get(n).controllers.update(c)
    P._LOADED[:] = loaded
    P._ENTRY_POINTS_LOADED[:] = ep
    R._RECORDS.clear()
    R._RECORDS.update(records)
    R._PROVIDERS.clear()
    R._PROVIDERS.update(providers)
    for name in set(sys.modules) - modules:
        if name.startswith("eatrun_"):
            del sys.modules[name]
