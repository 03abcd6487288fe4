"""What a run leaves: the run directory, figures, the Rerun recording and the video."""
