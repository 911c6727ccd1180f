"""Tests of lumifolia.sky."""
