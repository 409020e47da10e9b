"""``python -m glider_ocp``: the ``glider-ocp`` console script."""

from glider_ocp.app.cli import main

raise SystemExit(main())
