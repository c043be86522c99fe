"""Where the Hydra configs and world files are: one place, for a source checkout and a wheel."""

from __future__ import annotations

from pathlib import Path


def conf_dir() -> Path:
    """``tb3rl/conf`` inside an installed wheel (pyproject.toml maps the repository's ``conf/`` there),
    else the repository's top-level ``conf/`` (a checkout, or an editable install of one)."""
    package = Path(__file__).resolve().parent
    packaged = package / "conf"
    return packaged if packaged.is_dir() else package.parent / "conf"
