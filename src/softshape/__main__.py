"""``python -m softshape``: the command-line tool."""

from softshape.cli.main import main

raise SystemExit(main())
