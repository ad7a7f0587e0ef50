"""Training windows: 16 steps at 10 Hz cut from 30 Hz episodes, and their torch Dataset."""
