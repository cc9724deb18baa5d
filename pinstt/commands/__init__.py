"""One module per `pinstt` sub-command; each defines ``HELP``, ``add_arguments`` and ``run``."""
