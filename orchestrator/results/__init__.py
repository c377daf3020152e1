"""Results of a run: its outcome, outputs, summary, fault and rejection reports, progress."""
