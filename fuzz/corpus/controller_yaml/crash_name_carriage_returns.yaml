name: 
