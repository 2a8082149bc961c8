"""The chain's evaluators: generated code (and its lanes over numpy) and the numpy serial plan."""
