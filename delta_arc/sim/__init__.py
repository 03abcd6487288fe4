"""The loop: scenarios, the runner (the clock), the compiled loop and the run log."""
