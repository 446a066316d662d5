cameras:
  - name: "a\nb"
    kind: "x\ry"
