"""Finished stages of a study, one JSON file each: what `--resume` skips after a kill.

Each stage is written the moment it ends, atomically (`fdc_jax.common.files.write_json`), with the
key of the settings that made it; reading a stage of other settings is an error, so a resumed
study never mixes two studies' results. A study started without resume empties the folder.
"""

from __future__ import annotations

import hashlib
import json
import shutil
from pathlib import Path

import numpy as np


def settings_key(settings: dict) -> str:
    """16 hex digits of sha256 over the settings' sorted JSON (values by str where not JSON)."""
    text = json.dumps(settings, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def finite_or_none(x):
    """x with every NaN or infinite float as None (strict JSON; pandas reads None back as NaN)."""
    if isinstance(x, dict):
        return {k: finite_or_none(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [finite_or_none(v) for v in x]
    if isinstance(x, (float, np.floating)) and not np.isfinite(x):
        return None
    return x.item() if isinstance(x, np.generic) else x


class Stages:
    """The stages of one study in DIR/stages/.

    Args:
      out: the study's folder.
      settings: what the study depends on (a dict); its `settings_key` marks every stage.
      resume: keep the stages found (else the folder is emptied).
      enabled: False: nothing is read or written.
      folder: the folder's name in DIR (a study whose stages depend on different settings keeps two).
    """

    def __init__(self, out: Path, settings: dict, resume: bool, enabled: bool = True, folder: str = "stages"):
        self.dir, self.enabled = Path(out) / folder, enabled
        self.key = settings_key(settings)
        if enabled and not resume:
            shutil.rmtree(self.dir, ignore_errors=True)

    def _path(self, name: str) -> Path:
        return self.dir / ("".join(c if c.isalnum() or c in "._-+" else "_" for c in name) + ".json")

    def get(self, name: str):
        """The saved content of stage `name`, or None where it has not finished."""
        path = self._path(name)
        if not (self.enabled and path.is_file()):
            return None
        saved = json.loads(path.read_text())
        if saved.get("config_key") != self.key:
            raise ValueError(f"{path} was written by another config (key {saved.get('config_key')}, this one "
                             f"{self.key}): run without --resume, or use a new --out")
        return saved["content"]

    def put(self, name: str, content) -> None:
        """Record stage `name` as finished with `content` (plain data), atomically."""
        if self.enabled:
            from fdc_jax.common.files import write_json
            self.dir.mkdir(parents=True, exist_ok=True)
            write_json(self._path(name), {"config_key": self.key, "content": finite_or_none(content)})
