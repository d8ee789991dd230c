"""What makes a design runnable: its timing (TOPPRA) and the moves to and from its start."""
