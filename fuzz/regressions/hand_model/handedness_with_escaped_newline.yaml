format_version: 1
handedness: "ri\nght"
