"""Drivers: run one case file, a resolution study."""
