"""DSP role: PI, fuzzy-PID and fractional-order fuzzy-PID force control of the redundant axis 6, Oustaloup filters, and the dsp node."""
