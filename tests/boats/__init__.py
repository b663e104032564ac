"""Tests of the boat-side code (drivers, link, node, rehearsal)."""
