"""``python -m warpvofdp CASE.py [options]`` (see ``--help``)."""
from warpvofdp.cli import main

raise SystemExit(main())
