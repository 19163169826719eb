"""Visualisation: the site renderer (`render`) and Foxglove scenes for recordings (`foxglove`).

Shared, not a service: the MCAP recorder and `tosmnav render` use it; no core does. It imports
no service (tests/test_architecture.py).
"""
