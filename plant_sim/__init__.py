"""plant_sim: the 40 t parallel-hybrid truck of platform-paper.txt, simulated at 80 Hz."""
