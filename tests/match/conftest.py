"""Make this directory's helper modules (``test_matcher``'s toy library) importable."""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
