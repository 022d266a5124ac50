"""The `supsafe` command. Each sub-command group lives in its own module with a `register` function."""
