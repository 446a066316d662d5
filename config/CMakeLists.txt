# The default hand model and rig are compiled into the binary so that `handtrack demo` needs no
# files beside it; the same files load from disk with --model / --rig.
handtrack_embed_text(TARGET handtrack_config_embedded FILES hand_model.yaml rig_default.yaml tracker.yaml
  fingertip_detector.yaml)
handtrack_embed_text(TARGET handtrack_discriminative_config_embedded FILES discriminative.yaml)
