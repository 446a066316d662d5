segmentation:
