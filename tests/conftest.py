"""Shared test configuration: ``tests/`` on ``sys.path`` so that tests import ``_support``."""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
