segmentation: 5
