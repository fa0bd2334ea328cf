"""From a bare source tree (the package not installed), the tests import it from here."""

from __future__ import annotations

import sys
from pathlib import Path

try:
    import missionsim_progpy  # noqa: F401
except ImportError:
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
