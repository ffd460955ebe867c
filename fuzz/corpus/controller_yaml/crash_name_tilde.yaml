name: "~"
