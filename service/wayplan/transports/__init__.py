"""Transports: thin adapters that decode a request, call the engine, encode the reply."""
