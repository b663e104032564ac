"""``python -m hqp_caging`` runs the command-line interface."""

from hqp_caging.cli import main

raise SystemExit(main())
