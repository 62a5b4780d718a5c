"""``python -m mitori`` runs the CLI."""

from mitori.cli import main

raise SystemExit(main())
