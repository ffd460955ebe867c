motor:
  resistance: 1e308
