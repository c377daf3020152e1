"""Security: the access-control rules and the run's credentials (issued, read, applied to a session)."""
