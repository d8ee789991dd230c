"""Files and figures: output folders written whole, trajectory.csv, plots, and the design and
diagnosis reports."""
