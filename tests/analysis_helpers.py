"""Shared helper of the report tests: import an ``analyses/`` script as a module."""

import importlib.util
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def load_analysis(name: str):
    """Import ``analyses/<name>.py`` (registered in ``sys.modules``: dataclasses and pickling look it up)."""
    spec = importlib.util.spec_from_file_location(f"_analysis_{name}", ROOT / "analyses" / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod
    spec.loader.exec_module(mod)
    return mod
