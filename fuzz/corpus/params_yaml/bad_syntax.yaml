vehicle: [
