tf_min: 10
tf_max: 5
