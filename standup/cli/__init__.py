"""Command-line entry points (console scripts standup-train, -play, -export, -sim2sim; tools/*.py call the same)."""
