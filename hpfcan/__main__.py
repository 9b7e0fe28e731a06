"""`python -m hpfcan` runs the command-line interface."""

from hpfcan.cli import main

main()
