"""The `heli` command line (heli/cli.py assembles one module per subcommand; `python -m heli` runs it)."""
