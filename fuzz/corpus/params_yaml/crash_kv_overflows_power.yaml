motor:
  kv: 1e300
