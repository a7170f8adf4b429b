"""``python -m swarmfield`` runs the command-line interface."""

from swarmfield.cli import main

main()
