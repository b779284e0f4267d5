"""A dataset folder built by `data.py`, as the tools that read one start: its summary, the config it was
built with, and the template with its geometry (the first load of anny takes a while; see bodies.py)."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

from . import masks as M
from .data import DataConfig


@dataclass
class Built:
    summary: dict
    cfg: DataConfig
    tpl: object  # bodies.Template
    g: M.Geometry


def load_built(data: str | Path) -> Built:
    from .bodies import AnnyBodies

    summary = json.loads((Path(data) / "summary.json").read_text())
    cfg = DataConfig(**{k: v for k, v in summary["config"].items() if k != "recipe"})
    tpl = AnnyBodies().template
    return Built(summary, cfg, tpl, M.build_geometry(tpl))
