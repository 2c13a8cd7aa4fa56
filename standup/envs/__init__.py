"""Environments: the stand-up task composed from the scene, the reference motion and the managers."""
