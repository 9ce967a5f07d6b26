"""The --live page's parts: the run's state (state.py), the web app (app.py), frame pictures (frame.py)."""
