"""control stage of the fesgait pipeline."""
