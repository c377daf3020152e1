"""The agent's side of the wire: admission of samples, the inbox, state batches and telemetry."""
