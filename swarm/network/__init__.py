"""The network model: graphs, the topology schedule, rewiring, link impairments and the radio."""
