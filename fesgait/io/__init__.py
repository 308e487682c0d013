"""io stage of the fesgait pipeline."""
