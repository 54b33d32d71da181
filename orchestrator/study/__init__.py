"""Parameter studies: cases, the metric language, the sweep engine and its CLI."""
