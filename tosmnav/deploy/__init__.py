"""Deployment across machines: test certificates, secure Zenoh configs with ACL, site layouts."""
