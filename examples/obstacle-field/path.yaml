# The reference path of the formation's centre: straight through the obstacle field.
dim: 2
waypoints: [[2, 5], [32, 5]]
