"""``python -m swm_gym ...``: the ``swm-gym`` command line."""

from swm_gym.cli import main

raise SystemExit(main())
