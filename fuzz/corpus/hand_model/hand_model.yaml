%YAML:1.0
---
# The default hand model of handtrack: an adult right hand (Sridhar, Oulasvirta, Theobalt,
# ICCV 2013, Section 3), with a Sum-of-Gaussians body model after Stoll et al., ICCV 2011.
# Read by src/model/model_io.cc (LoadHandModel); SaveHandModel writes the same layout.
#
# Frames. Every length is in millimetres. The palm frame is the hand's local frame: origin at the
# wrist, +x toward the thumb side of a right hand, +y from the wrist toward the fingers, +z the
# palmar normal (out of the palm). A bone's frame sits at its proximal joint with +y along the
# bone; +x is its flexion axis, +z the direction positive flexion curls it to. A left hand is this
# description mirrored (x -> -x) after forward kinematics, so files always describe a right hand.
#
# Fields.
#   format_version     1
#   name               free text
#   handedness         right | left
#   units              mm (the only unit)
#   palm_centre        palm-centre site (Dexter 1's sixth point) in the palm frame
#   palm_slab_centre   optional: centre of the palm's skin slab (default: palm_centre); a fitted
#                      model moves its palm-centre site without moving its skin
#   palm_half_extents  half width (x), half length (y), half thickness (z) of that slab
#   skin_rgb           mean skin colour for rendering, each channel in [0, 1]
#   bones              the skeleton, 16 bones with exactly these names; each:
#     name               unique
#     parent             parent bone's name, "" for the palm (the root)
#     offset             proximal joint in the parent's frame
#     rest_rotation_deg  [rx, ry, rz]: the bone's rest orientation in the parent frame,
#                        R = Rz(rz) Ry(ry) Rx(rx), degrees
#     length             proximal to distal joint along the bone's +y (> 0)
#     flex_param         joint-angle name (see joint_limits) rotating the bone about its +x, or ""
#     abd_param          joint-angle name rotating it about -z of the frame before flexion, or ""
#     radius_proximal    skin radius at the proximal joint (> 0), for the mesh
#     radius_distal      skin radius at the distal joint (> 0)
#   The bone's frame in its parent: T = Trans(offset) * R_rest * Rz(-abd) * Rx(flex), so positive
#   flexion curls toward the palm and positive abduction turns a bone toward the thumb side (+x).
#   joint_limits       param name -> [lower, upper] in degrees, for the 20 joint angles (all
#                      required). Global translation and rotation are unbounded unless listed.
#   gaussians          the SoG body model (Stoll et al. 2011, Eq. 1), 30 isotropic Gaussians; each:
#     bone               name of the bone it is rigidly attached to
#     offset             centre in that bone's frame
#     sigma              standard deviation (> 0)
#     colour_rgb         mean colour, each channel in [0, 1]
#     weight             w_j of the similarity energy (> 0)
#
# Dimensions: adult hand of about the 50th percentile (wrist to middle-finger MCP 92 mm, palm
# width 82 mm). Phalanx lengths proximal/middle/distal: index 40/24/20, middle 45/28/22,
# ring 43/27/21, little 33/19/18; thumb metacarpal/proximal/distal 45/32/25.
format_version: 1
name: "default adult right hand"
handedness: right
units: mm
palm_centre: [ 1., 46., 0. ]
palm_half_extents: [ 41., 48., 14. ]
skin_rgb: [ 0.85, 0.64, 0.52 ]

bones:
  - { name: palm, parent: "", offset: [ 0., 0., 0. ], rest_rotation_deg: [ 0., 0., 0. ],
      length: 92., flex_param: "", abd_param: "", radius_proximal: 14., radius_distal: 14. }

  # Thumb: the carpometacarpal (CMC) saddle joint sits near the wrist on the radial side, slightly
  # palmar (the thenar eminence). The rest rotation points the metacarpal 40 degrees out from the
  # hand's long axis (Rz(-40)) and turns it about its own axis (Ry(-60)) so that it flexes across
  # the palm toward the little finger, as a real thumb opposes.
  - { name: thumb_metacarpal, parent: palm, offset: [ 24., 20., 8. ],
      rest_rotation_deg: [ 0., -60., -40. ], length: 45.,
      flex_param: thumb_cmc_flex, abd_param: thumb_cmc_abd, radius_proximal: 14., radius_distal: 11.5 }
  - { name: thumb_proximal, parent: thumb_metacarpal, offset: [ 0., 45., 0. ],
      rest_rotation_deg: [ 0., 0., 0. ], length: 32.,
      flex_param: thumb_mcp_flex, abd_param: "", radius_proximal: 11.5, radius_distal: 10.5 }
  - { name: thumb_distal, parent: thumb_proximal, offset: [ 0., 32., 0. ],
      rest_rotation_deg: [ 0., 0., 0. ], length: 25.,
      flex_param: thumb_ip_flex, abd_param: "", radius_proximal: 10.5, radius_distal: 9. }

  # Fingers: the proximal phalanx starts at the MCP joint (offset in the palm frame); a slight rest
  # splay (rz) fans the fingers out as in a relaxed flat hand.
  - { name: index_proximal, parent: palm, offset: [ 27., 88., 0. ],
      rest_rotation_deg: [ 0., 0., -3. ], length: 40.,
      flex_param: index_mcp_flex, abd_param: index_mcp_abd, radius_proximal: 10., radius_distal: 9. }
  - { name: index_middle, parent: index_proximal, offset: [ 0., 40., 0. ],
      rest_rotation_deg: [ 0., 0., 0. ], length: 24.,
      flex_param: index_pip_flex, abd_param: "", radius_proximal: 9., radius_distal: 8. }
  - { name: index_distal, parent: index_middle, offset: [ 0., 24., 0. ],
      rest_rotation_deg: [ 0., 0., 0. ], length: 20.,
      flex_param: index_dip_flex, abd_param: "", radius_proximal: 8., radius_distal: 7. }

  - { name: middle_proximal, parent: palm, offset: [ 8., 92., 0. ],
      rest_rotation_deg: [ 0., 0., 0. ], length: 45.,
      flex_param: middle_mcp_flex, abd_param: middle_mcp_abd, radius_proximal: 10.5, radius_distal: 9.5 }
  - { name: middle_middle, parent: middle_proximal, offset: [ 0., 45., 0. ],
      rest_rotation_deg: [ 0., 0., 0. ], length: 28.,
      flex_param: middle_pip_flex, abd_param: "", radius_proximal: 9.5, radius_distal: 8.5 }
  - { name: middle_distal, parent: middle_middle, offset: [ 0., 28., 0. ],
      rest_rotation_deg: [ 0., 0., 0. ], length: 22.,
      flex_param: middle_dip_flex, abd_param: "", radius_proximal: 8.5, radius_distal: 7.5 }

  - { name: ring_proximal, parent: palm, offset: [ -11., 88., 0. ],
      rest_rotation_deg: [ 0., 0., 3. ], length: 43.,
      flex_param: ring_mcp_flex, abd_param: ring_mcp_abd, radius_proximal: 10., radius_distal: 9. }
  - { name: ring_middle, parent: ring_proximal, offset: [ 0., 43., 0. ],
      rest_rotation_deg: [ 0., 0., 0. ], length: 27.,
      flex_param: ring_pip_flex, abd_param: "", radius_proximal: 9., radius_distal: 8. }
  - { name: ring_distal, parent: ring_middle, offset: [ 0., 27., 0. ],
      rest_rotation_deg: [ 0., 0., 0. ], length: 21.,
      flex_param: ring_dip_flex, abd_param: "", radius_proximal: 8., radius_distal: 7. }

  - { name: little_proximal, parent: palm, offset: [ -28., 79., 0. ],
      rest_rotation_deg: [ 0., 0., 8. ], length: 33.,
      flex_param: little_mcp_flex, abd_param: little_mcp_abd, radius_proximal: 8.5, radius_distal: 7.5 }
  - { name: little_middle, parent: little_proximal, offset: [ 0., 33., 0. ],
      rest_rotation_deg: [ 0., 0., 0. ], length: 19.,
      flex_param: little_pip_flex, abd_param: "", radius_proximal: 7.5, radius_distal: 6.8 }
  - { name: little_distal, parent: little_middle, offset: [ 0., 19., 0. ],
      rest_rotation_deg: [ 0., 0., 0. ], length: 18.,
      flex_param: little_dip_flex, abd_param: "", radius_proximal: 6.8, radius_distal: 6. }

# Joint limits, degrees. Fingers after the static constraints of Lin, Wu & Huang, "Modeling the
# constraints of human hand motion" (HUMO 2000): MCP flexion 0..90 with the hyperextension of
# about 20 degrees that Lee & Kunii ("Model-based analysis of hand posture", IEEE CG&A 1995) allow,
# PIP 0..110, DIP 0..90, MCP abduction -15..15 (positive toward the thumb side for every finger).
# Thumb after the ranges collected by Cobos et al., "Efficient human hand kinematics for
# manipulation tasks" (IROS 2008): CMC flexion/extension and abduction of about 50-60 degrees,
# MCP flexion about 60, IP flexion 80 with about 15 degrees of hyperextension.
joint_limits:
  thumb_cmc_flex: [ -15., 55. ]
  thumb_cmc_abd: [ -15., 45. ]
  thumb_mcp_flex: [ -10., 60. ]
  thumb_ip_flex: [ -15., 80. ]
  index_mcp_flex: [ -20., 90. ]
  index_mcp_abd: [ -15., 15. ]
  index_pip_flex: [ 0., 110. ]
  index_dip_flex: [ 0., 90. ]
  middle_mcp_flex: [ -20., 90. ]
  middle_mcp_abd: [ -15., 15. ]
  middle_pip_flex: [ 0., 110. ]
  middle_dip_flex: [ 0., 90. ]
  ring_mcp_flex: [ -20., 90. ]
  ring_mcp_abd: [ -15., 15. ]
  ring_pip_flex: [ 0., 110. ]
  ring_dip_flex: [ 0., 90. ]
  little_mcp_flex: [ -20., 90. ]
  little_mcp_abd: [ -15., 15. ]
  little_pip_flex: [ 0., 110. ]
  little_dip_flex: [ 0., 90. ]

# The 30 Gaussians: 10 on the palm (three rows across it), per finger 2 on the proximal phalanx and
# 1 each on the middle and distal ones, and on the thumb 2 on the metacarpal, 1 each on the
# proximal and distal phalanges. Each sigma is about the skin radius there, so the Gaussians'
# one-sigma spheres fill the skin volume. Colours: the palm slightly redder, the fingertips lighter.
gaussians:
  # Palm: near the wrist, mid-palm, and below the knuckles.
  - { bone: palm, offset: [ -16., 20., 0. ], sigma: 17., colour_rgb: [ 0.84, 0.61, 0.51 ], weight: 1. }
  - { bone: palm, offset: [ 4., 20., 0. ], sigma: 17., colour_rgb: [ 0.84, 0.61, 0.51 ], weight: 1. }
  - { bone: palm, offset: [ 24., 22., 2. ], sigma: 16., colour_rgb: [ 0.84, 0.61, 0.51 ], weight: 1. }
  - { bone: palm, offset: [ -27., 48., 0. ], sigma: 15., colour_rgb: [ 0.84, 0.61, 0.51 ], weight: 1. }
  - { bone: palm, offset: [ -9., 48., 0. ], sigma: 16., colour_rgb: [ 0.84, 0.61, 0.51 ], weight: 1. }
  - { bone: palm, offset: [ 10., 48., 0. ], sigma: 16., colour_rgb: [ 0.84, 0.61, 0.51 ], weight: 1. }
  - { bone: palm, offset: [ 28., 48., 0. ], sigma: 15., colour_rgb: [ 0.84, 0.61, 0.51 ], weight: 1. }
  - { bone: palm, offset: [ -22., 74., 0. ], sigma: 15., colour_rgb: [ 0.84, 0.62, 0.52 ], weight: 1. }
  - { bone: palm, offset: [ 0., 76., 0. ], sigma: 15., colour_rgb: [ 0.84, 0.62, 0.52 ], weight: 1. }
  - { bone: palm, offset: [ 22., 74., 0. ], sigma: 15., colour_rgb: [ 0.84, 0.62, 0.52 ], weight: 1. }
  # Thumb.
  - { bone: thumb_metacarpal, offset: [ 0., 12., 0. ], sigma: 12., colour_rgb: [ 0.85, 0.63, 0.52 ], weight: 1. }
  - { bone: thumb_metacarpal, offset: [ 0., 34., 0. ], sigma: 11., colour_rgb: [ 0.85, 0.63, 0.52 ], weight: 1. }
  - { bone: thumb_proximal, offset: [ 0., 16., 0. ], sigma: 10., colour_rgb: [ 0.86, 0.65, 0.54 ], weight: 1. }
  - { bone: thumb_distal, offset: [ 0., 12., 0. ], sigma: 9., colour_rgb: [ 0.88, 0.68, 0.58 ], weight: 1. }
  # Index.
  - { bone: index_proximal, offset: [ 0., 10., 0. ], sigma: 9., colour_rgb: [ 0.86, 0.65, 0.54 ], weight: 1. }
  - { bone: index_proximal, offset: [ 0., 30., 0. ], sigma: 9., colour_rgb: [ 0.86, 0.65, 0.54 ], weight: 1. }
  - { bone: index_middle, offset: [ 0., 12., 0. ], sigma: 8.5, colour_rgb: [ 0.86, 0.65, 0.54 ], weight: 1. }
  - { bone: index_distal, offset: [ 0., 10., 0. ], sigma: 8., colour_rgb: [ 0.88, 0.68, 0.58 ], weight: 1. }
  # Middle.
  - { bone: middle_proximal, offset: [ 0., 11., 0. ], sigma: 9.5, colour_rgb: [ 0.86, 0.65, 0.54 ], weight: 1. }
  - { bone: middle_proximal, offset: [ 0., 34., 0. ], sigma: 9., colour_rgb: [ 0.86, 0.65, 0.54 ], weight: 1. }
  - { bone: middle_middle, offset: [ 0., 14., 0. ], sigma: 9., colour_rgb: [ 0.86, 0.65, 0.54 ], weight: 1. }
  - { bone: middle_distal, offset: [ 0., 11., 0. ], sigma: 8., colour_rgb: [ 0.88, 0.68, 0.58 ], weight: 1. }
  # Ring.
  - { bone: ring_proximal, offset: [ 0., 11., 0. ], sigma: 9., colour_rgb: [ 0.86, 0.65, 0.54 ], weight: 1. }
  - { bone: ring_proximal, offset: [ 0., 32., 0. ], sigma: 9., colour_rgb: [ 0.86, 0.65, 0.54 ], weight: 1. }
  - { bone: ring_middle, offset: [ 0., 13.5, 0. ], sigma: 8.5, colour_rgb: [ 0.86, 0.65, 0.54 ], weight: 1. }
  - { bone: ring_distal, offset: [ 0., 10.5, 0. ], sigma: 8., colour_rgb: [ 0.88, 0.68, 0.58 ], weight: 1. }
  # Little.
  - { bone: little_proximal, offset: [ 0., 8., 0. ], sigma: 8., colour_rgb: [ 0.86, 0.65, 0.54 ], weight: 1. }
  - { bone: little_proximal, offset: [ 0., 25., 0. ], sigma: 7.5, colour_rgb: [ 0.86, 0.65, 0.54 ], weight: 1. }
  - { bone: little_middle, offset: [ 0., 9.5, 0. ], sigma: 7.5, colour_rgb: [ 0.86, 0.65, 0.54 ], weight: 1. }
  - { bone: little_distal, offset: [ 0., 9., 0. ], sigma: 7., colour_rgb: [ 0.88, 0.68, 0.58 ], weight: 1. }
