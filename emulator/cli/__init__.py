"""The ``emulator`` command line. Importing it remembers a SIGTERM from then on (:mod:`.early_stop`)."""

from emulator.cli import early_stop

early_stop.install()
