"""The `hapc` command line: `main` assembles the commands each concern declares."""
