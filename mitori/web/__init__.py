"""The browser page: click a broadcast clip's joints, match them, look at the answer (``mitori annotate``,
``mitori view``). Standard-library HTTP server, plain HTML/CSS/JavaScript in ``static/``."""
