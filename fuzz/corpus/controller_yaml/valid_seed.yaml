preset: seed
