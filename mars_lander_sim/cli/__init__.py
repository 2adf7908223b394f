"""The `mars-lander` command: main.py and one cmd_<name>.py per subcommand."""
