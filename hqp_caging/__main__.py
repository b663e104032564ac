"""``python -m hqp_caging`` runs the command-line interface."""

from hqp_caging.app.cli import main

raise SystemExit(main())
