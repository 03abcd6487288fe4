"""Allows ``python -m delta_arc``."""

from delta_arc.cli import main

raise SystemExit(main())
