"""Security: the access-control rules and the run's credentials (issued, read, applied to a session)."""

CREDENTIALS_ENV = "SWARM_CREDENTIALS"
"""The environment variable that names a process's credentials folder when ``--credentials`` is not given."""
