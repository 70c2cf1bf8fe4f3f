"""``python -m jacserve`` runs the CLI."""

from .cli.main import main

raise SystemExit(main())
