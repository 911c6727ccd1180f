"""Tests of lumifolia.plants."""
