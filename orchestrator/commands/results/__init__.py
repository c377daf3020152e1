"""Commands that look at a run: its Rerun view (from the recording, or live) and its report."""
