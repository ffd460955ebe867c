? log10_Q: [-1, 5]
l{ogTs: [0.005, fl@@&0.05]
outur_