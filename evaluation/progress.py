"""The test bench shows progress with the simulator's progress bar."""

from plant_sim.progress import ProgressBar

__all__ = ["ProgressBar"]
