"""Presentation: text, tables, report files, plots and replays of tracked runs and searches.

The core (robot, tasks, path, dae, tracker, search) never imports this package.
"""
