"""cli stage of the fesgait pipeline."""
