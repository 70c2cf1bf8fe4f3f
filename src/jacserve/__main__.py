"""``python -m jacserve`` runs the CLI."""

from .cli import main

raise SystemExit(main())
