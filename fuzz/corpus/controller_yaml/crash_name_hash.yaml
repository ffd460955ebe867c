name: "#x"
