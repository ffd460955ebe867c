name: "x\ny"
