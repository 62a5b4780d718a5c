"""``mitori demo``: the whole pipeline on the built-in synthetic capture, scored against its ground truth.

:mod:`mitori.demo.config` is the ``[demo]`` table; :mod:`mitori.demo.run` writes the scene's input files, runs
the session and scores it. Names load on first use.
"""

from base.lazy import lazy_exports

_EXPORTS = {name: "mitori.demo.run" for name in (
    "DEMO_BOARD", "CLICKED_JOINTS", "run_demo", "summary_table", "write_inputs", "session_config", "match_score",
    "calibration_score", "score", "write_board_images")}
_EXPORTS["DemoConfig"] = "mitori.demo.config"
__all__ = sorted(_EXPORTS)
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
