"""Types of the tree-shaped documents the package reads and writes.

Reports and summaries (JSON), parameter files (YAML) and recorded metadata are
trees of mappings, lists and scalars; these aliases name them instead of ``Any``.
"""
from __future__ import annotations

from typing import Mapping, Union

#: A value of a JSON or YAML document, as ``json.loads`` / ``yaml.safe_load`` give it.
JSON = Union[None, bool, int, float, str, list["JSON"], dict[str, "JSON"]]
#: A JSON or YAML object: the top level of a report, a summary or a parameter file.
JSONObject = dict[str, JSON]
#: A read-only view of one (what a function only reads).
JSONMapping = Mapping[str, JSON]
