"""Baseline controllers with ``LyapunovController``'s API (``update(t, State, Reference)``),
for comparisons (``quad-compare``): pure, numpy in, numpy out."""
