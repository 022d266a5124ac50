"""Simulation: the vehicle model, the simulator, the gymnasium environments and their wrappers, the emulated reality gap, rendering."""
