"""One call from files to a report: read the config and the data, diagnose, write the report."""
from __future__ import annotations

import json
from pathlib import Path
from typing import Sequence

from ...jsontypes import JSONObject
from ...model.config import read_params_file, tire_params, wheel_names
from .diagnose import Diagnosis, diagnose
from .measured import Topics, load
from .report import write_report


def run_diagnosis(data: str | Path, config: str | Path, report_dir: str | Path, *, measured_topic: str | None = None,
                  wheel: str | None = None, frame: str | None = None, group_column: str | None = None,
                  sinkage_zero: str = "global", candidates: Sequence[str] | None = None, seed: int = 0,
                  progress: bool | None = False) -> tuple[Diagnosis, JSONObject, list[Path]]:
    """Diagnose DATA ('cmu', a steady CSV, or an MCAP bag) against the tyre of ``config``.

    Returns:
        The diagnosis, the contents of ``summary.json`` (see :mod:`.summary`) and the files written.

    Raises:
        DataError, ConfigError, ParameterError: unusable data or configuration (the message names them).
        ValueError: an unknown candidate or option.
    """
    flat = read_params_file(config)
    name = wheel or wheel_names(flat)[0]
    base = tire_params(flat, name)
    measured = load(str(data), base.radius_m, measured_topic, Topics.from_config(flat, name, base.radius_m),
                    group_column)
    result = diagnose(measured, base, candidates=candidates, seed=seed, progress=progress, frame=frame,
                      group_column=group_column, sinkage_zero=sinkage_zero)
    files = write_report(result, report_dir)
    summary = json.loads((Path(report_dir) / "summary.json").read_text())
    return result, summary, files
