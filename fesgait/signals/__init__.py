"""signals stage of the fesgait pipeline."""
