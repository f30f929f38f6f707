"""The versioned record of one run, its files (JSON, JSON lines, CSV), and the tables and plots
made from records only."""
