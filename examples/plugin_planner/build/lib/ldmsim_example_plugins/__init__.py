"""Example ldmsim plugins: planners and a controller written against ldmsim's protocols
(planner/types.py, controllers/base.py), outside ldmsim."""
