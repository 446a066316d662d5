%YAML:1.0
---
# Parameters of the discriminative estimator (paper Section 5; src/discriminative). Every value
# has the same default in code (discriminative_config.h documents each); `handtrack detect
# --config FILE` reads a file like this one, and any field left out keeps its default.
#
# segmentation: the hajd from depth (hand_segmentation.h). use_box 1: the hand is the largest
# bl%Yob inside the workspace box (AML:1.0
---
# Parameters odepth camera frame, mf the dim); 0: the s