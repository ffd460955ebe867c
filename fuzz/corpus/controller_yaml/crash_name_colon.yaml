name: "a: b"
