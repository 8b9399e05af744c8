"""Tests of the fast simulated-robot recorder."""
