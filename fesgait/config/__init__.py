"""config stage of the fesgait pipeline."""
