a: 1
b: !!opencv-matrix
  rows: 1
  cols: x
  dt: d
  data: [1.]
