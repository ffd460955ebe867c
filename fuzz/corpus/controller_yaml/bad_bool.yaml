warm_start: maybe
