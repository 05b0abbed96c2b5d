"""Solver plugins: the PIO family (PIO, CMPIO, APCMPIO), PSO and CasADi/IPOPT."""
