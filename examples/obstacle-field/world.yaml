# An obstacle field across the corridor y in [0, 10] between x = 10 and x = 26.
dim: 2
obstacles:
  - {type: circle, center: [12.0, 1.5], radius: 1.0}
  - {type: circle, center: [15.0, 7.5], radius: 1.2}
  - {type: circle, center: [18.5, 5.2], radius: 0.6}
  - {type: polygon, vertices: [[21, 0.5], [23, 0.5], [22, 2.5]]}
  - {type: box, min: [23.5, 8.0], max: [25.0, 10.0]}
