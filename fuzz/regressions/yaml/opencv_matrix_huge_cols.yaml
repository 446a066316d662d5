m: !!opencv-matrix
  rows: 1
  cols: 2147483647
  dt: d
  data: [ 1., 2. ]
