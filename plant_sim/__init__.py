"""plant_sim: the 40 t parallel-hybrid truck of the report (docs/readings.md), simulated at 80 Hz."""
