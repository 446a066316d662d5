segmentation: [1, 2]
