"""Cross-cutting pieces: settings, database, errors, security, templating."""
