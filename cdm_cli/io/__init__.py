"""Input and output: measurements read (`frf`), files read and written whole or not at all (`files`)."""
