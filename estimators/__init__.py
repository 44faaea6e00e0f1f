"""Estimators: what the controller needs that no sensor measures directly."""
