"""Looking at a run: Rerun views (offline and live), their layout and data, paper-style figures, the profile table."""
