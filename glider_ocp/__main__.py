"""``python -m glider_ocp``: the ``glider-ocp`` console script."""

from glider_ocp.app.cli import console_main

raise SystemExit(console_main())
