"""The command line, `clotho-mission`: one thin module per sub-command, listed in main.py."""
