"""Map decoding, in one place: wire map specs -> Grid or Graph."""
