"""``python -m warpvofdp CASE.py [options]`` (see ``--help``)."""
from .cli import main

raise SystemExit(main())
