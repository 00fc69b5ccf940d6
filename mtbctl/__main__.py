"""``python -m mtbctl`` runs the command line."""

from mtbctl.cli import main

main()
