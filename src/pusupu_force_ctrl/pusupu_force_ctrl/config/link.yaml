# The PMAC -> DSP link of the rig (pusupu_force_ctrl.role.SetpointLink). Scenarios override
# with a `link:` section (any subset of these keys).
#
# Dou et al. 2014, section 4: the PMAC controls axes 1-5, the DSP branch 6's force with its
# own load cell, and "to keep the redundant force synchronous with the platform's pose the
# DSP fixes its time base with the PMAC through a serial port". Neither paper gives the
# link's speed. A serial frame carrying a time stamp or a setpoint (about 8 bytes of
# 10 bits, start/stop included) at 115.2 kbit/s, the usual top rate of a PMAC's and a
# DSP's UART, takes 0.7 ms on the wire; with the sender's and the receiver's interrupt
# latency that is about 1 ms: at the 1 kHz control rate the DSP acts on the setpoint of
# the period before. The delay is a time, so it stays the link's at any control rate; the
# DSP acts once per period, so it is applied in the nearest whole number of periods
# (8 at 8 kHz, 2 at 2.259 kHz: 0.885 ms) and the run's summary reports the rounding
# (link.delay_rounding_s). Wen et al. 2017 simulate without a link (their setting has no
# delay): set delay_s: 0 to compare with their model alone.
delay_s: 0.001            # [s], in [0, 600], less than the run; applied in whole control periods
setpoint_rate_hz: null    # a new setpoint this often, held in between; null: every period
