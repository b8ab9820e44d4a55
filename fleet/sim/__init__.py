"""Offline experiments over many swarms: dynamics, statistics, initial swarms, figures."""
