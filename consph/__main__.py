"""`python -m consph`: the command line (consph.run.cli), as the `consph` command."""
from consph.run.cli import main

raise SystemExit(main())
