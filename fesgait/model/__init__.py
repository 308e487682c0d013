"""model stage of the fesgait pipeline."""
