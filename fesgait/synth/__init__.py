"""synth stage of the fesgait pipeline."""
