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

from typing import TYPE_CHECKING

from eatrun.util.lazy import lazy_names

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
    **dict.fromkeys(("EXPORT_FORMATS", "export_run", "format_inspection", "inspect_mcap", "iter_mcap_json",
                     "mcap_attachment", "mcap_eatrun_metadata", "mcap_inputs", "mcap_scenario_text",
                     "read_mcap_columns"), ".reader"),
    **dict.fromkeys(("CHUNK_SIZE", "INPUT_MEDIA_TYPE", "FORMAT_VERSION", "LIBRARY", "MAX_REFERENCE_ORDER",
                     "METADATA_NAME", "RESOLVED_ATTACHMENT", "PERTURBATION_TOPIC", "SAMPLE_TOPICS",
                     "SOURCE_ATTACHMENT", "YAML_MEDIA_TYPE", "McapLogError", "is_mcap_file"), ".schemas"),
    **dict.fromkeys(("write_mcap", "write_mcap_from_folder"), ".writer"),
}
"""Each public name -> the module (of this package) that defines it, loaded on first use."""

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
__getattr__, __dir__ = lazy_names(__name__, _MODULE_OF)
