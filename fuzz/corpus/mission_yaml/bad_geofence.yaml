geofence: {min: [0, 0, 0], max: [1, -1, 1]}
