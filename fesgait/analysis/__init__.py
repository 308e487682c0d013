"""analysis stage of the fesgait pipeline."""
