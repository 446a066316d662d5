%YAML:1.0
---
number: 1.5
integer: 3
text: "a string"
flat: [1, 2, 3, 4, 5, 6]
vector: [1., 2., 3.]
matrix: !!opencv-matrix
  rows: 2
  cols: 3
  dt: d
  data: [ 1., 2., 3., 4., 5., 6. ]
nested: { a: 1, b: [x, y] }
empty:
