"""Peer solvers (other codes) for the error-vs-runtime benchmark."""
