"""Configuration: scenario and subject files (typed YAML, validated with file and field in every
error), the muscle parameter arrays they imply, and where the bundled data live."""
