"""The simulated world: road geometry, maps, sensors, vehicles and the loop."""
