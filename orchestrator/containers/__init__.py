"""Containers: the docker compose file of a scenario."""
