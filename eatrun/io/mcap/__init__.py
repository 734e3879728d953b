"""``log.mcap``: every sample, event and metric of a run in one self-describing file.

- :mod:`~eatrun.io.mcap.schemas`: the topics (``/state``, ``/reference``, ``/input``,
  ``/error``, ``/tracking``, events, metrics) and their JSON schemas with units;
- :mod:`~eatrun.io.mcap.writer`: writing a log from a run (or from a run folder's CSV);
- :mod:`~eatrun.io.mcap.reader`: reading columns, attachments and metadata back, ``eatrun
  inspect`` and ``eatrun export``.
"""

from __future__ import annotations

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
