"""``log.mcap``: every sample, event and metric of a run in one self-describing file.

- :mod:`~eatrun.io.mcap.schemas`: the topics (``/state``, ``/reference``, ``/input``,
  ``/error``, ``/tracking``, events, metrics) and their JSON schemas with units;
- :mod:`~eatrun.io.mcap.writer`: writing a log from a run (or from a run folder's CSV);
- :mod:`~eatrun.io.mcap.reader`: reading columns, attachments and metadata back, ``eatrun
  inspect`` and ``eatrun export``.

The names below are imported from their module on first use (PEP 562), so that writing a
log (``eatrun simulate``) does not import the reader and the mcap library's reading side.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from eatrun.io.mcap.reader import (
        EXPORT_FORMATS,
        export_run,
        format_inspection,
        inspect_mcap,
        is_mcap_file,
        iter_mcap_json,
        mcap_attachment,
        mcap_eatrun_metadata,
        mcap_inputs,
        mcap_scenario_text,
        read_mcap_columns,
    )
    from eatrun.io.mcap.schemas import (
        CHUNK_SIZE,
        INPUT_MEDIA_TYPE,
        FORMAT_VERSION,
        LIBRARY,
        MAX_REFERENCE_ORDER,
        METADATA_NAME,
        RESOLVED_ATTACHMENT,
        PERTURBATION_TOPIC,
        SAMPLE_TOPICS,
        SOURCE_ATTACHMENT,
        YAML_MEDIA_TYPE,
        McapLogError,
    )
    from eatrun.io.mcap.writer import (
        write_mcap,
        write_mcap_from_folder,
    )

_MODULE_OF = {
    "EXPORT_FORMATS": "eatrun.io.mcap.reader",
    "export_run": "eatrun.io.mcap.reader",
    "format_inspection": "eatrun.io.mcap.reader",
    "inspect_mcap": "eatrun.io.mcap.reader",
    "is_mcap_file": "eatrun.io.mcap.schemas",
    "iter_mcap_json": "eatrun.io.mcap.reader",
    "mcap_attachment": "eatrun.io.mcap.reader",
    "mcap_eatrun_metadata": "eatrun.io.mcap.reader",
    "mcap_inputs": "eatrun.io.mcap.reader",
    "mcap_scenario_text": "eatrun.io.mcap.reader",
    "read_mcap_columns": "eatrun.io.mcap.reader",
    "CHUNK_SIZE": "eatrun.io.mcap.schemas",
    "INPUT_MEDIA_TYPE": "eatrun.io.mcap.schemas",
    "FORMAT_VERSION": "eatrun.io.mcap.schemas",
    "LIBRARY": "eatrun.io.mcap.schemas",
    "MAX_REFERENCE_ORDER": "eatrun.io.mcap.schemas",
    "METADATA_NAME": "eatrun.io.mcap.schemas",
    "RESOLVED_ATTACHMENT": "eatrun.io.mcap.schemas",
    "PERTURBATION_TOPIC": "eatrun.io.mcap.schemas",
    "SAMPLE_TOPICS": "eatrun.io.mcap.schemas",
    "SOURCE_ATTACHMENT": "eatrun.io.mcap.schemas",
    "YAML_MEDIA_TYPE": "eatrun.io.mcap.schemas",
    "McapLogError": "eatrun.io.mcap.schemas",
    "write_mcap": "eatrun.io.mcap.writer",
    "write_mcap_from_folder": "eatrun.io.mcap.writer",
}
"""Each public name -> the module that defines it."""

__all__ = [
    "CHUNK_SIZE",
    "EXPORT_FORMATS",
    "FORMAT_VERSION",
    "LIBRARY",
    "MAX_REFERENCE_ORDER",
    "INPUT_MEDIA_TYPE",
    "METADATA_NAME",
    "McapLogError",
    "RESOLVED_ATTACHMENT",
    "PERTURBATION_TOPIC",
    "SAMPLE_TOPICS",
    "SOURCE_ATTACHMENT",
    "YAML_MEDIA_TYPE",
    "export_run",
    "format_inspection",
    "inspect_mcap",
    "is_mcap_file",
    "iter_mcap_json",
    "mcap_attachment",
    "mcap_eatrun_metadata",
    "mcap_inputs",
    "mcap_scenario_text",
    "read_mcap_columns",
    "write_mcap",
    "write_mcap_from_folder",
]


def __getattr__(name: str) -> Any:
    module = _MODULE_OF.get(name)
    if module is None:
        raise AttributeError(f"module 'eatrun.io.mcap' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
