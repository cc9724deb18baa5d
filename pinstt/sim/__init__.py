"""Online half: closed-loop simulation, MCAP logs, plots."""
