optimiser:
  max_iterations: 5
  ::SearchFinger
