"""Reproduce the paper's experiments (Tables 2, 3 and 4) with more seeds and statistics."""
