"""Commands that prepare a swarm for containers and other hosts: compose and stack files, credentials."""
