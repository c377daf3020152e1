"""The wire: the Zenoh key expressions of a run and the encoding of what goes over them."""
